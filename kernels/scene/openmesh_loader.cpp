// PLY/OBJ/OFF/STL -> SceneData via OpenMesh. OpenMesh accepts some broken files quietly
// (a short ASCII PLY, an OBJ "v nan" line it drops, faces with bad indices it skips), so a
// cheap scan of the file's own declarations runs first and turns those into clear errors.
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "common/stopwatch.h"
#include "scene/geometry_budget.h"
#include "scene/load_scene.h"

namespace hardline {
namespace {

using Clock = std::chrono::steady_clock;
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw SceneError(path, "cannot open the file for reading");
  std::string bytes(static_cast<size_t>(in.tellg()), '\0');
  in.seekg(0);
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!in) throw SceneError(path, "cannot read the file");
  return bytes;
}

// Parses a number the way the formats write them (from_chars rejects a leading '+').
template <typename T>
bool parse_number(std::string_view token, T& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  return ec == std::errc() && end == token.data() + token.size();
}

// An index as the file wrote it, without undefined double -> integer conversions.
std::string number_text(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15) return std::to_string(static_cast<int64_t>(v));
  std::ostringstream out;
  out << v;
  return out.str();
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

std::string triangle_limit(uint64_t faces, size_t limit) {
  return "declares " + std::to_string(faces) + " faces, over the limit of " + std::to_string(limit) +
         " triangles (LoadOptions::max_triangles / --max-triangles)";
}

// ---- PLY: the header's promises, checked against the body ----------------------------

enum class PlyType { None, I8, U8, I16, U16, I32, U32, F32, F64 };

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::None;        // value type (the element type for lists)
  PlyType count_type = PlyType::None;  // set for a list only
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  enum class Format { Ascii, BinaryLittle, BinaryBig } format = Format::Ascii;
  std::vector<PlyElement> elements;
  size_t body = 0;  // offset of the first byte after end_header's newline
};

PlyType ply_type(const std::string& t) {
  if (t == "char" || t == "int8") return PlyType::I8;
  if (t == "uchar" || t == "uint8") return PlyType::U8;
  if (t == "short" || t == "int16") return PlyType::I16;
  if (t == "ushort" || t == "uint16") return PlyType::U16;
  if (t == "int" || t == "int32") return PlyType::I32;
  if (t == "uint" || t == "uint32") return PlyType::U32;
  if (t == "float" || t == "float32") return PlyType::F32;
  if (t == "double" || t == "float64") return PlyType::F64;
  return PlyType::None;
}

int ply_type_size(PlyType t) {
  switch (t) {
    case PlyType::I8: case PlyType::U8: return 1;
    case PlyType::I16: case PlyType::U16: return 2;
    case PlyType::I32: case PlyType::U32: case PlyType::F32: return 4;
    case PlyType::F64: return 8;
    default: return 0;
  }
}

// Strict on purpose: OpenMesh's own header parser hangs or aborts on some malformed lines
// (a non-numeric version, a list without an element type, a negative count).
PlyHeader parse_ply_header(const std::string& path, const std::string& file) {
  const auto bad = [&](const std::string& why) {
    return SceneError(path, "cannot read as PLY (file is truncated, corrupt or not a PLY file): " + why);
  };
  PlyHeader h;
  size_t pos = 0;
  bool saw_format = false;
  for (int line_no = 1;; ++line_no) {
    const size_t eol = file.find('\n', pos);
    if (eol == std::string::npos) throw bad("no end_header line");
    std::istringstream line{file.substr(pos, eol - pos)};
    pos = eol + 1;
    std::vector<std::string> w;
    for (std::string word; line >> word;) w.push_back(word);
    const std::string where = "header line " + std::to_string(line_no) + ": ";
    if (line_no == 1) {
      if (w.size() != 1 || w[0] != "ply") throw bad("the first line is not 'ply'");
      continue;
    }
    if (w.empty()) throw bad(where + "empty");
    const std::string& key = w[0];
    if (key == "end_header" && w.size() == 1) break;
    if (key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      double version = 0.0;
      // PLY has one version; OpenMesh reads it as a float and loops for ever on one that overflows.
      if (saw_format || w.size() != 3 || !parse_number(w[2], version) || version != 1.0)
        throw bad(where + "expected 'format TYPE 1.0'");
      if (w[1] == "ascii") h.format = PlyHeader::Format::Ascii;
      else if (w[1] == "binary_little_endian") h.format = PlyHeader::Format::BinaryLittle;
      else if (w[1] == "binary_big_endian") h.format = PlyHeader::Format::BinaryBig;
      else throw bad(where + "unknown format '" + w[1] + "'");
      saw_format = true;
    } else if (key == "element") {
      PlyElement e;
      if (w.size() != 3 || !parse_number(w[2], e.count)) throw bad(where + "expected 'element NAME COUNT'");
      // OpenMesh reads counts as unsigned int, and loops for ever on one past it.
      if (e.count > std::numeric_limits<int32_t>::max()) throw bad(where + "an element count past 2^31 - 1");
      e.name = w[1];
      h.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (h.elements.empty()) throw bad(where + "property before any element");
      PlyProperty p;
      const bool list = w.size() == 5 && w[1] == "list";
      if (!list && w.size() != 3) throw bad(where + "expected 'property TYPE NAME' or 'property list TYPE TYPE NAME'");
      p.type = ply_type(w[list ? 3 : 1]);
      p.count_type = list ? ply_type(w[2]) : PlyType::None;
      p.name = w.back();
      const bool integer_count = p.count_type != PlyType::F32 && p.count_type != PlyType::F64;
      if (p.type == PlyType::None || (list && (p.count_type == PlyType::None || !integer_count)))
        throw bad(where + "unknown property type");
      h.elements.back().properties.push_back(std::move(p));
    } else {
      throw bad(where + "unexpected '" + key + "'");
    }
  }
  if (!saw_format) throw bad("no format line");
  // OpenMesh's own header reader crashes on a file with faces and no vertex element.
  if (std::none_of(h.elements.begin(), h.elements.end(), [](const PlyElement& e) { return e.name == "vertex"; }))
    throw bad("no vertex element");
  for (const PlyElement& e : h.elements) {
    const auto has = [&e](const char* name, bool list) {
      return std::any_of(e.properties.begin(), e.properties.end(), [&](const PlyProperty& p) {
        return p.name == name && (p.count_type != PlyType::None) == list;
      });
    };
    if (e.name == "vertex" && !(has("x", false) && has("y", false) && has("z", false)))
      throw bad("the vertex element has no x, y and z properties");
    if (e.name == "face" && !(has("vertex_indices", true) || has("vertex_index", true)))
      throw bad("the face element has no vertex_indices list");
    // Records of no bytes would let a count of 2^64 spin the scan and OpenMesh's reserve.
    if (e.properties.empty() && e.count > 0) throw bad("element '" + e.name + "' has a count but no properties");
  }
  h.body = pos;
  return h;
}

// Reads the body's values one at a time, ASCII tokens or binary scalars alike.
class PlyCursor {
 public:
  PlyCursor(const std::string& file, const PlyHeader& h) : file_(file), pos_(h.body), format_(h.format) {}

  // False at the end of the data; throws (via `bad`) on a token that is not a number.
  template <typename Bad>
  bool next(PlyType type, double& value, const Bad& bad) {
    if (format_ == PlyHeader::Format::Ascii) {
      while (pos_ < file_.size() && is_space(file_[pos_])) ++pos_;
      if (pos_ >= file_.size()) return false;
      const size_t start = pos_;
      while (pos_ < file_.size() && !is_space(file_[pos_])) ++pos_;
      const std::string_view token(file_.data() + start, pos_ - start);
      // Integers (face lists: most of a mesh's tokens) parse several times faster as such.
      int64_t integer = 0;
      const bool is_float = type == PlyType::F32 || type == PlyType::F64;
      if (!is_float && parse_number(token, integer)) {
        value = static_cast<double>(integer);
        return true;
      }
      if (!parse_number(token, value)) throw bad("'" + std::string(token.substr(0, 32)) + "' is not a number");
      return true;
    }
    const int size = ply_type_size(type);
    if (file_.size() - pos_ < static_cast<size_t>(size)) return false;
    unsigned char b[8];
    std::memcpy(b, file_.data() + pos_, size);
    pos_ += size;
    if (format_ == PlyHeader::Format::BinaryBig) std::reverse(b, b + size);  // we run little-endian
    value = binary_value(type, b);
    return true;
  }

 private:
  static double binary_value(PlyType t, const unsigned char* b) {
    const auto get = [b](auto v) { std::memcpy(&v, b, sizeof v); return static_cast<double>(v); };
    switch (t) {
      case PlyType::I8: return get(int8_t{});
      case PlyType::U8: return get(uint8_t{});
      case PlyType::I16: return get(int16_t{});
      case PlyType::U16: return get(uint16_t{});
      case PlyType::I32: return get(int32_t{});
      case PlyType::U32: return get(uint32_t{});
      case PlyType::F32: return get(float{});
      default: return get(double{});
    }
  }

  const std::string& file_;
  size_t pos_;
  PlyHeader::Format format_;
};

struct PlyCounts {
  uint64_t vertices = 0;
  uint64_t faces = 0;
};

// Walks every record the header declares: finds truncation, non-finite positions and
// face indices past the vertex count, none of which OpenMesh reports.
PlyCounts check_ply(const std::string& path, const std::string& file, const LoadOptions& options) {
  const PlyHeader h = parse_ply_header(path, file);
  PlyCounts declared;
  for (const PlyElement& e : h.elements) {
    if (e.name == "vertex") declared.vertices = e.count;
    if (e.name == "face") declared.faces = e.count;
  }
  if (declared.faces > options.max_triangles) throw SceneError(path, triangle_limit(declared.faces, options.max_triangles));
  GeometryBudget count(path, options, "", " (polygons split into fans)");
  count.add_vertices(declared.vertices);

  PlyCursor cursor(file, h);
  for (const PlyElement& e : h.elements) {
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    for (uint64_t r = 0; r < e.count; ++r) {
      const auto bad = [&](const std::string& why) {
        return SceneError(path, "corrupt PLY: " + e.name + " " + std::to_string(r) + ": " + why);
      };
      const auto truncated = [&] {
        const std::string what = e.name == "vertex" ? "vertices" : e.name == "face" ? "faces" : e.name + " elements";
        return SceneError(path, "truncated: header declares " + std::to_string(e.count) + " " + what +
                                    ", file has " + std::to_string(r));
      };
      for (const PlyProperty& p : e.properties) {
        double v = 0.0;
        if (p.count_type == PlyType::None) {
          if (!cursor.next(p.type, v, bad)) throw truncated();
          if (is_vertex && (p.name == "x" || p.name == "y" || p.name == "z") && !std::isfinite(v))
            throw SceneError(path, "vertex " + std::to_string(r) + " is not finite (NaN or Inf)");
          continue;
        }
        double n = 0.0;
        if (!cursor.next(p.count_type, n, bad)) throw truncated();
        if (!(n >= 0 && n <= 4294967295.0) || n != std::floor(n))
          throw bad("list length " + std::to_string(n) + " is not a count");
        const bool indices = is_face && (p.name == "vertex_indices" || p.name == "vertex_index");
        if (indices && n < 3) throw bad("a face of " + number_text(n) + " vertices (at least 3)");
        if (indices) count.add_polygon(static_cast<uint64_t>(n));
        for (uint64_t k = 0; k < static_cast<uint64_t>(n); ++k) {
          if (!cursor.next(p.type, v, bad)) throw truncated();
          if (indices && !(v >= 0 && v < static_cast<double>(declared.vertices)))
            throw SceneError(path, "face " + std::to_string(r) + " refers to vertex " + number_text(v) +
                                       " but the file has " + std::to_string(declared.vertices) + " vertices");
        }
      }
    }
  }
  return declared;
}

// ---- OBJ: vertices OpenMesh would drop, face indices it would skip -------------------

void check_obj(const std::string& path, const std::string& file, const LoadOptions& options) {
  GeometryBudget count(path, options, "", " (polygons split into fans)");
  uint64_t vertices = 0;
  size_t pos = 0;
  for (uint64_t line_no = 1; pos < file.size(); ++line_no) {
    size_t eol = file.find('\n', pos);
    if (eol == std::string::npos) eol = file.size();
    std::string_view line(file.data() + pos, eol - pos);
    pos = eol + 1;
    while (!line.empty() && is_space(line.front())) line.remove_prefix(1);
    if (line.size() < 2 || !is_space(line[1]) || (line[0] != 'v' && line[0] != 'f')) continue;
    const bool vertex = line[0] == 'v';
    line.remove_prefix(2);
    const std::string where = "line " + std::to_string(line_no);
    int coords = 0;
    uint64_t corners = 0;
    while (true) {
      while (!line.empty() && is_space(line.front())) line.remove_prefix(1);
      if (line.empty()) break;
      if (line.front() == '#') {
        // OpenMesh reads on past a comment in a face line (and asserts on a face it found no
        // vertex in): refused rather than read two ways.
        if (!vertex) throw SceneError(path, where + ": a comment inside a face line is not supported");
        break;
      }
      size_t len = 0;
      while (len < line.size() && !is_space(line[len])) ++len;
      const std::string_view token = line.substr(0, len);
      line.remove_prefix(len);
      if (vertex) {
        if (coords++ >= 3) break;  // a 4th value (w) or vertex colours: not positions
        double v = 0.0;
        if (!parse_number(token, v))
          throw SceneError(path, where + ": vertex coordinate '" + std::string(token) + "' is not a number");
        if (!std::isfinite(v))
          throw SceneError(path, "vertex " + std::to_string(vertices) + " (" + where + ") is not finite (NaN or Inf)");
        continue;
      }
      int64_t index = 0;  // "i", "i/t", "i//n", "i/t/n": the vertex is the first number
      if (!parse_number(token.substr(0, token.find('/')), index) || index == 0)
        throw SceneError(path, where + ": face index '" + std::string(token) + "' is not a vertex number");
      // Negative indices count back from the latest vertex (-1 is the last one).
      const uint64_t magnitude = index > 0 ? static_cast<uint64_t>(index) : 0 - static_cast<uint64_t>(index);
      if (magnitude > vertices)
        throw SceneError(path, where + ": face refers to vertex " + std::to_string(index) + " but the file has " +
                                   std::to_string(vertices) + " vertices before it");
      ++corners;
    }
    if (vertex) {
      if (coords < 3) throw SceneError(path, where + ": a vertex needs 3 coordinates");
      ++vertices;
      count.add_vertices(1);
    } else {
      if (corners < 3) throw SceneError(path, where + ": a face needs at least 3 vertices");
      count.add_polygon(corners);
    }
  }
}

// ---- OFF: counts up front, then one vertex or face per line ---------------------------

// Splits the next non-empty, non-comment line into tokens; false at the end of the file.
bool next_line(const std::string& file, size_t& pos, std::vector<std::string_view>& tokens) {
  while (pos < file.size()) {
    size_t eol = file.find('\n', pos);
    if (eol == std::string::npos) eol = file.size();
    std::string_view line(file.data() + pos, eol - pos);
    pos = eol + 1;
    line = line.substr(0, line.find('#'));
    tokens.clear();
    while (true) {
      while (!line.empty() && is_space(line.front())) line.remove_prefix(1);
      if (line.empty()) break;
      size_t len = 0;
      while (len < line.size() && !is_space(line[len])) ++len;
      tokens.push_back(line.substr(0, len));
      line.remove_prefix(len);
    }
    if (!tokens.empty()) return true;
  }
  return false;
}

// Every number on a vertex or face line, colours and the rest of the line included, must be one
// OpenMesh's stream can hold as an int or a float: one that overflows fails the stream, and
// OpenMesh then uses counts it never read (a fuzzer's 44-digit number on a face line led to a
// 4 GiB face; tests/fuzz/corpus/off/regress-coordinate-past-float.off).
void check_off_numbers(const std::string& path, const std::vector<std::string_view>& t, const std::string& what) {
  for (const std::string_view token : t) {
    double v = 0.0;
    if (!parse_number(token, v) || !(std::abs(v) < 2147483647.0))
      throw SceneError(path, what + "'s line holds '" + std::string(token.substr(0, 24)) +
                                 "', not a number below 2^31 in magnitude");
  }
}

// ASCII OFF only (binary OFF is left to OpenMesh): truncation, non-finite vertices and face
// indices past the vertex count, which OpenMesh would pad, keep or skip without failing.
// Returns the declared vertex count, or nothing for the variants it leaves unchecked.
std::optional<uint64_t> check_off(const std::string& path, const std::string& file, const LoadOptions& options) {
  // OpenMesh's OFF reader knows no comments: a "#" line before the counts failed its stream, and
  // it reserved for counts it never read (13.7 GB for tests/fuzz/corpus/off/cube_quads_comment.off).
  if (file.find('#') != std::string::npos)
    throw SceneError(path, "comments ('#') are not supported in OFF files");
  size_t pos = 0;
  std::vector<std::string_view> t;
  if (!next_line(file, pos, t) || t[0].find("OFF") == std::string_view::npos)
    throw SceneError(path, "cannot read as OFF (file is truncated, corrupt or not a OFF file): no OFF keyword");
  // OpenMesh reserves for a binary OFF's counts before reading a face; there is no scan here
  // that would bound them, and the format is rare.
  // OpenMesh takes "BINARY" anywhere on the first line, whatever separates it.
  if (file.substr(0, file.find('\n')).find("BINARY") != std::string::npos)
    throw SceneError(path, "binary OFF is not supported; use ASCII OFF or PLY");
  // The keyword is [ST][C][N]OFF, each letter adding numbers after a vertex's three. "4OFF"
  // and "nOFF" change the layout itself, and OpenMesh read the face counts of a body laid out
  // so unchecked (a fuzzer's "OFF4OFF" asked it for a 4 GiB face): they are refused.
  static const std::regex keyword("(ST)?C?N?OFF");
  if (!std::regex_match(t[0].begin(), t[0].end(), keyword)) {
    throw SceneError(path, "the OFF keyword '" + std::string(t[0].substr(0, 16)) +
                               "' is not supported (OFF, COFF, NOFF, CNOFF, STOFF ...; no 4OFF or nOFF)");
  }
  // "OFF 4 4 6": OpenMesh reads no vertex after counts on the keyword's line, and the file
  // would be refused as truncated, which it is not.
  if (t.size() > 1) throw SceneError(path, "counts on the OFF line itself are not supported; put them on the next line");
  // OpenMesh reads the counts, a vertex's coordinates (and normal, for N) and a face's corners
  // as a stream of numbers, then skips the rest of the line; this scan reads line by line.
  // Each line must hold what OpenMesh takes from it, or the two part ways (a fuzzer's NOFF
  // whose vertex line held 3 numbers, not 6, had OpenMesh read a face of 1.1 G corners).
  const size_t vertex_numbers = t[0].find('N') != std::string_view::npos ? 6 : 3;
  if (!next_line(file, pos, t)) throw SceneError(path, "truncated: no vertex and face counts");
  uint64_t nv = 0, nf = 0, ne = 0;
  // Exactly the three counts: OpenMesh reads on past them into the first vertex.
  if (t.size() != 3 || !parse_number(t[0], nv) || !parse_number(t[1], nf) || !parse_number(t[2], ne) ||
      ne > uint64_t(std::numeric_limits<int32_t>::max()))
    throw SceneError(path, "cannot read as OFF (file is truncated, corrupt or not a OFF file): bad vertex/face counts");
  if (nf > options.max_triangles) throw SceneError(path, triangle_limit(nf, options.max_triangles));
  GeometryBudget count(path, options, "", " (polygons split into fans)");
  count.add_vertices(nv);
  for (uint64_t i = 0; i < nv; ++i) {
    if (!next_line(file, pos, t))
      throw SceneError(path, "truncated: header declares " + std::to_string(nv) + " vertices, file has " + std::to_string(i));
    for (size_t k = 0; k < vertex_numbers; ++k) {
      double v = 0.0;
      if (k >= t.size() || !parse_number(t[k], v))
        throw SceneError(path, "corrupt OFF: vertex " + std::to_string(i) + " does not have " +
                                   std::to_string(vertex_numbers) + " numbers on its line");
      if (!std::isfinite(v)) throw SceneError(path, "vertex " + std::to_string(i) + " is not finite (NaN or Inf)");
    }
    check_off_numbers(path, t, "vertex " + std::to_string(i));
  }
  for (uint64_t f = 0; f < nf; ++f) {
    if (!next_line(file, pos, t))
      throw SceneError(path, "truncated: header declares " + std::to_string(nf) + " faces, file has " + std::to_string(f));
    uint64_t n = 0;
    if (!parse_number(t[0], n) || n >= t.size())
      throw SceneError(path, "corrupt OFF: face " + std::to_string(f) + " lists fewer vertices than it says");
    check_off_numbers(path, t, "face " + std::to_string(f));
    // OpenMesh reads no corner of a face of 0 and moves on to read the rest of its line as the
    // next face (a fuzzer's "0 -10" then asked it for a face of 4 G corners).
    if (n < 3) throw SceneError(path, "corrupt OFF: face " + std::to_string(f) + " has " + std::to_string(n) +
                                          " vertices; a face needs at least 3");
    // OpenMesh skips the rest of a vertex's line but not of a face's: numbers after the
    // corners (a face colour) are read as the next face (a fuzzer's "4 2 0 4 6 -6 2" asked
    // for a face of 4 G corners; "3 0 1 2 255 0 0" silently lost the next face).
    if (t.size() != n + 1)
      throw SceneError(path, "corrupt OFF: face " + std::to_string(f) + " has numbers after its " + std::to_string(n) +
                                 " vertex indices (face colours are not supported)");
    count.add_polygon(n);
    for (size_t k = 1; k <= n; ++k) {
      int64_t index = -1;
      if (!parse_number(t[k], index) || index < 0 || static_cast<uint64_t>(index) >= nv)
        throw SceneError(path, "face " + std::to_string(f) + " refers to vertex " + std::string(t[k]) +
                                   " but the file has " + std::to_string(nv) + " vertices");
    }
  }
  return nv;
}

// ---- STL: a binary file states its triangle count ------------------------------------

void check_stl(const std::string& path, const LoadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  char head[84] = {};
  in.read(head, sizeof head);
  const uint64_t size = std::filesystem::file_size(path);
  const bool says_solid = std::strncmp(head, "solid", 5) == 0;
  uint32_t declared = 0;
  std::memcpy(&declared, head + 80, 4);
  const uint64_t binary_size = 84 + 50ull * declared;
  if (says_solid && (size < 84 || binary_size != size)) return;  // ASCII: OpenMesh parses it
  if (size < 84)
    throw SceneError(path, "cannot read as STL (file is truncated, corrupt or not a STL file): " +
                               std::to_string(size) + " bytes is shorter than a binary STL header");
  if (size < binary_size)
    throw SceneError(path, "truncated: header declares " + std::to_string(declared) + " triangles, file has " +
                               std::to_string((size - 84) / 50));
  if (declared > options.max_triangles) throw SceneError(path, triangle_limit(declared, options.max_triangles));
}

// ---- reading ------------------------------------------------------------------------

// OpenMesh's readers are process-wide singletons holding per-read state, so reads are
// serialised. Its log streams print straight to stderr; they are muted while a read runs
// (muted, not redirected: OpenMesh's stream disconnect() leaks each target it removes).
class OpenMeshSession {
 public:
  OpenMeshSession() : lock_(mutex()), err_was_on_(::omerr().is_enabled()), log_was_on_(::omlog().is_enabled()) {
    ::omerr().disable();
    ::omlog().disable();
  }
  ~OpenMeshSession() {
    ::omerr().flush();
    ::omlog().flush();
    if (err_was_on_) ::omerr().enable();
    if (log_was_on_) ::omlog().enable();
  }
  OpenMeshSession(const OpenMeshSession&) = delete;
  OpenMeshSession& operator=(const OpenMeshSession&) = delete;

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  bool err_was_on_;
  bool log_was_on_;
};

std::string upper_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  if (!ext.empty()) ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::toupper(c); });
  return ext;
}

// `file_vertices`: how many vertices the file itself has; OpenMesh appends copies of the
// vertices of non-manifold faces after them, copying positions but not normals.
SceneData convert(const std::string& path, const OmMesh& mesh, const OpenMesh::IO::Options& got,
                  std::optional<uint64_t> file_vertices) {
  SceneData data;
  data.source = path;
  Material material;
  material.name = "default";
  material.base_color = glm::vec3(0.8f);
  material.specular = 0.1f;
  data.materials.push_back(material);

  TriangleMesh out;
  out.name = std::filesystem::path(path).stem().string();
  out.material = 0;
  const size_t nv = mesh.n_vertices();
  out.positions.resize(nv);
  for (size_t i = 0; i < nv; ++i) {
    const OmMesh::Point& p = mesh.point(OmMesh::VertexHandle(static_cast<int>(i)));
    out.positions[i] = glm::vec3(p[0], p[1], p[2]);
  }
  if (file_vertices && got.vertex_has_normal() && mesh.has_vertex_normals()) {
    out.normals.assign(nv, glm::vec3(0.0f));  // zero: validate_and_complete computes it
    for (size_t i = 0; i < std::min<uint64_t>(nv, *file_vertices); ++i) {
      const OmMesh::Normal& n = mesh.normal(OmMesh::VertexHandle(static_cast<int>(i)));
      out.normals[i] = glm::vec3(n[0], n[1], n[2]);
    }
  }
  out.triangles.reserve(mesh.n_faces());
  for (const auto face : mesh.faces()) {  // TriMesh already split any polygon into a fan
    glm::uvec3 tri(0);
    int k = 0;
    for (const auto v : face.vertices()) {
      if (k < 3) tri[k] = static_cast<unsigned>(v.idx());
      ++k;
    }
    if (k == 3) out.triangles.push_back(tri);
  }
  data.meshes.push_back(std::move(out));
  return data;
}

}  // namespace

SceneData load_openmesh(const std::string& path, const LoadOptions& options, const LoadProgress& progress) {
  auto start = Clock::now();
  const std::string format = upper_extension(path);
  std::optional<uint64_t> file_vertices;  // known for PLY and plain ASCII OFF
  if (format == "PLY") file_vertices = check_ply(path, read_file(path), options).vertices;
  if (format == "OBJ") check_obj(path, read_file(path), options);
  if (format == "OFF") file_vertices = check_off(path, read_file(path), options);
  if (format == "STL") check_stl(path, options);

  OmMesh mesh;
  OpenMesh::IO::Options opts;
  // Normals only where the file gives one per vertex (PLY, NOFF). OpenMesh's OBJ reader
  // leaves vertices no face gave a "vn" uninitialised, and its STL reader claims normals
  // it never sets; those get computed normals instead. Texture coordinates are not read:
  // these formats get one untextured material.
  if (file_vertices) {
    mesh.request_vertex_normals();
    opts += OpenMesh::IO::Options::VertexNormal;
  }
  bool ok = false;
  {
    OpenMeshSession session;
    ok = OpenMesh::IO::read_mesh(mesh, path, opts);
  }
  if (!ok)
    throw SceneError(path, "cannot read as " + format + " (file is truncated, corrupt or not a " + format + " file)");
  if (file_vertices && mesh.n_vertices() < *file_vertices)
    throw SceneError(path, "truncated: header declares " + std::to_string(*file_vertices) + " vertices, file has " +
                               std::to_string(mesh.n_vertices()));
  if (progress) progress({"read", ms_since(start)});

  start = Clock::now();
  SceneData data = convert(path, mesh, opts, file_vertices);
  if (progress) progress({"convert", ms_since(start)});
  return data;
}

}  // namespace hardline
