// glTF 2.0 (.gltf/.glb) -> SceneData via tinygltf. tinygltf parses and decodes images but
// does not check accessor bounds, so every read here is range-checked against its buffer.
#include <stb_image.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <map>
#include <string>
#include <vector>

#include <glm/gtc/matrix_inverse.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>

#include "common/stopwatch.h"
#include "scene/geometry_budget.h"
#include "scene/load_scene.h"

namespace hardline {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kMaxDepth = 1000;  // real assets nest a few dozen levels; this bounds the recursion

// tinygltf's messages, on one line and short enough for a log or an HTTP error body.
std::string one_line(std::string s) {
  if (s.size() > 1000) s = s.substr(0, 1000) + "...";
  std::replace(s.begin(), s.end(), '\n', ' ');
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// ---- accessors ------------------------------------------------------------------

int component_size(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

int component_count(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    default: return 0;  // matrices are never vertex data we read
  }
}

// One accessor's bytes, checked to lie inside its bufferView and buffer.
struct AccessorView {
  const unsigned char* data = nullptr;
  size_t count = 0;
  size_t stride = 0;
  int component_type = 0;
  int components = 0;
  bool normalized = false;
};

class Converter {
 public:
  Converter(const std::string& path, const tinygltf::Model& model, const LoadOptions& options)
      : path_(path), model_(model), options_(options) {}

  SceneData run();

 private:
  [[noreturn]] void fail(const std::string& problem) const { throw SceneError(path_, problem); }

  AccessorView view(int accessor_index, const std::string& what) const;
  std::vector<float> read_floats(int accessor_index, const std::string& what, int components,
                                 bool allow_normalized_ints) const;
  std::vector<uint32_t> read_indices(int accessor_index, const std::string& what) const;

  void visit(int node_index, const glm::dmat4& parent, int depth);
  void add_mesh(int mesh_index, const glm::dmat4& world);
  void add_primitive(const tinygltf::Mesh& mesh, int mesh_index, int prim_index, const glm::dmat4& world);
  int material_for(int gltf_material);
  int texture_for(int gltf_texture);

  const std::string& path_;
  const tinygltf::Model& model_;
  const LoadOptions& options_;
  SceneData data_;
  std::map<int, int> material_map_;  // glTF material -> SceneData material
  std::map<int, int> texture_map_;   // glTF image -> SceneData texture
  int default_material_ = -1;
  GeometryBudget budget_{path_, options_, " (instances counted)", " (instances counted)"};  // all instances so far
  size_t visits_ = 0;
};

AccessorView Converter::view(int accessor_index, const std::string& what) const {
  if (accessor_index < 0 || static_cast<size_t>(accessor_index) >= model_.accessors.size())
    fail(what + " refers to accessor " + std::to_string(accessor_index) + ", which does not exist");
  const tinygltf::Accessor& acc = model_.accessors[accessor_index];
  const std::string name = what + " (accessor " + std::to_string(accessor_index) + ")";
  if (acc.sparse.isSparse) fail(name + " is a sparse accessor, which this loader does not support");

  AccessorView v;
  v.count = acc.count;
  v.component_type = acc.componentType;
  v.components = component_count(acc.type);
  v.normalized = acc.normalized;
  const size_t element = static_cast<size_t>(component_size(acc.componentType)) * v.components;
  if (element == 0) fail(name + " has an invalid component type or element type");
  // Zero-filled accessors only make sense with sparse data, which is refused above.
  if (acc.bufferView < 0) fail(name + " has no bufferView (zero-filled accessors are not supported)");

  if (static_cast<size_t>(acc.bufferView) >= model_.bufferViews.size())
    fail(name + " refers to bufferView " + std::to_string(acc.bufferView) + ", which does not exist");
  const tinygltf::BufferView& bv = model_.bufferViews[acc.bufferView];
  if (bv.buffer < 0 || static_cast<size_t>(bv.buffer) >= model_.buffers.size())
    fail(name + ": bufferView " + std::to_string(acc.bufferView) + " refers to a missing buffer");
  const std::vector<unsigned char>& buffer = model_.buffers[bv.buffer].data;
  // Sizes come from the file: compare in 64 bits without ever forming an out-of-range pointer.
  const uint64_t buf_size = buffer.size();
  if (bv.byteOffset > buf_size || bv.byteLength > buf_size - bv.byteOffset)
    fail(name + ": bufferView " + std::to_string(acc.bufferView) + " (bytes " + std::to_string(bv.byteOffset) +
         "+" + std::to_string(bv.byteLength) + ") lies past the end of its buffer (" + std::to_string(buf_size) +
         " bytes); the file is truncated or corrupt");
  v.stride = bv.byteStride ? bv.byteStride : element;
  if (v.stride < element) fail(name + ": byteStride " + std::to_string(v.stride) + " is smaller than an element");
  if (v.count > 0) {
    const uint64_t last = static_cast<uint64_t>(v.count - 1);
    if (last > bv.byteLength / v.stride ||  // also keeps last * stride from overflowing
        acc.byteOffset > bv.byteLength || last * v.stride + element > bv.byteLength - acc.byteOffset)
      fail(name + ": " + std::to_string(v.count) + " elements from byte " + std::to_string(acc.byteOffset) +
           " lie past the end of bufferView " + std::to_string(acc.bufferView) + " (" +
           std::to_string(bv.byteLength) + " bytes); the file is truncated or corrupt");
  }
  v.data = buffer.data() + bv.byteOffset + acc.byteOffset;
  return v;
}

template <typename T>
T load(const unsigned char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));  // glTF is little-endian, as is every target we build for
  return value;
}

// One component as float; normalised integers map to [0,1] or [-1,1] as the spec says.
float component(const unsigned char* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return load<float>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? load<uint8_t>(p) / 255.0f : load<uint8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return normalized ? load<uint16_t>(p) / 65535.0f : load<uint16_t>(p);
    case TINYGLTF_COMPONENT_TYPE_BYTE: return normalized ? std::max(load<int8_t>(p) / 127.0f, -1.0f) : load<int8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_SHORT:
      return normalized ? std::max(load<int16_t>(p) / 32767.0f, -1.0f) : load<int16_t>(p);
    default: return 0.0f;
  }
}

std::vector<float> Converter::read_floats(int accessor_index, const std::string& what, int components,
                                          bool allow_normalized_ints) const {
  const AccessorView v = view(accessor_index, what);
  const bool is_float = v.component_type == TINYGLTF_COMPONENT_TYPE_FLOAT;
  const bool is_norm = allow_normalized_ints && v.normalized &&
                       (v.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                        v.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  if (v.components != components || (!is_float && !is_norm))
    fail(what + " (accessor " + std::to_string(accessor_index) + ") must be " + std::to_string(components) +
         "-component float" + (allow_normalized_ints ? " or normalized unsigned byte/short" : "") +
         " (quantized meshes, KHR_mesh_quantization, are not supported)");
  std::vector<float> out(v.count * components, 0.0f);
  const int size = component_size(v.component_type);
  for (size_t i = 0; i < v.count; ++i)
    for (int c = 0; c < components; ++c)
      out[i * components + c] = component(v.data + i * v.stride + c * size, v.component_type, v.normalized);
  return out;
}

std::vector<uint32_t> Converter::read_indices(int accessor_index, const std::string& what) const {
  const AccessorView v = view(accessor_index, what);
  if (v.components != 1 || (v.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
                            v.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
                            v.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
    fail(what + " (accessor " + std::to_string(accessor_index) + ") must be scalar unsigned byte/short/int");
  std::vector<uint32_t> out(v.count, 0);
  for (size_t i = 0; i < v.count; ++i) {
    const unsigned char* p = v.data + i * v.stride;
    switch (v.component_type) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: out[i] = load<uint8_t>(p); break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: out[i] = load<uint16_t>(p); break;
      default: out[i] = load<uint32_t>(p); break;
    }
  }
  return out;
}

// ---- materials and textures -------------------------------------------------------

float srgb_to_linear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// Base-colour images are sRGB-encoded (glTF spec); we keep linear RGB, dropping alpha.
Texture decode_texture(const tinygltf::Image& image, const std::string& name, const std::string& path) {
  const int comps = image.component;
  const int bytes = image.bits == 16 ? 2 : image.bits == 8 ? 1 : 0;
  if (image.width <= 0 || image.height <= 0 || comps < 1 || comps > 4 || bytes == 0)
    throw SceneError(path, "image '" + name + "' was not decoded (" + std::to_string(image.width) + "x" +
                               std::to_string(image.height) + ", " + std::to_string(comps) + " components, " +
                               std::to_string(image.bits) + " bits); only 8/16-bit images with 1-4 channels work");
  const size_t texels = static_cast<size_t>(image.width) * static_cast<size_t>(image.height);
  if (image.image.size() < texels * comps * bytes)
    throw SceneError(path, "image '" + name + "' holds fewer bytes than its size says");

  Texture t;
  t.name = name;
  t.width = image.width;
  t.height = image.height;
  t.rgb.resize(texels * 3);
  float lut[256];  // 8-bit images: one pow per code value instead of per texel
  for (int i = 0; i < 256; ++i) lut[i] = srgb_to_linear(i / 255.0f);
  const unsigned char* src = image.image.data();
  for (size_t i = 0; i < texels; ++i) {
    float c[4];
    for (int k = 0; k < std::min(comps, 3); ++k) {
      const unsigned char* p = src + (i * comps + k) * bytes;
      c[k] = bytes == 1 ? lut[*p] : srgb_to_linear(load<uint16_t>(p) / 65535.0f);
    }
    const bool grey = comps < 3;  // 1: grey, 2: grey + alpha
    t.rgb[i * 3 + 0] = c[0];
    t.rgb[i * 3 + 1] = grey ? c[0] : c[1];
    t.rgb[i * 3 + 2] = grey ? c[0] : c[2];
  }
  return t;
}

int Converter::texture_for(int gltf_texture) {
  if (gltf_texture < 0) return -1;
  if (static_cast<size_t>(gltf_texture) >= model_.textures.size())
    fail("a material refers to texture " + std::to_string(gltf_texture) + ", which does not exist");
  const int source = model_.textures[gltf_texture].source;
  if (source < 0) return -1;  // e.g. only a KHR_texture_basisu / EXT_texture_webp source: not decoded here
  if (static_cast<size_t>(source) >= model_.images.size())
    fail("texture " + std::to_string(gltf_texture) + " refers to image " + std::to_string(source) +
         ", which does not exist");
  if (auto it = texture_map_.find(source); it != texture_map_.end()) return it->second;
  const tinygltf::Image& image = model_.images[source];
  const bool named_file = !image.uri.empty() && image.uri.rfind("data:", 0) != 0;  // not a data URI
  const std::string name = !image.name.empty() ? image.name : named_file ? image.uri : "image " + std::to_string(source);
  data_.textures.push_back(decode_texture(image, name, path_));
  const int index = static_cast<int>(data_.textures.size()) - 1;
  texture_map_[source] = index;
  return index;
}

double number(const tinygltf::ExtensionMap& ext, const char* extension, const char* key, double fallback) {
  const auto it = ext.find(extension);
  if (it == ext.end() || !it->second.Has(key)) return fallback;
  const tinygltf::Value& v = it->second.Get(key);
  return v.IsNumber() ? v.GetNumberAsDouble() : fallback;
}

// PBR -> Phong, deliberately simple: metals get a strong highlight (Ks 0.5), dielectrics a
// faint one (Ks 0.1); the exponent follows roughness via the usual n = 2/alpha^2 - 2, alpha = r^2.
Material convert_material(const tinygltf::Material& m, int index) {
  const tinygltf::PbrMetallicRoughness& pbr = m.pbrMetallicRoughness;
  Material out;
  out.name = m.name.empty() ? "material " + std::to_string(index) : m.name;
  // The spec bounds colours to [0,1] and the IOR to >= 1; out-of-range files are clamped.
  const auto unit = [](double v) { return std::isfinite(v) ? static_cast<float>(std::clamp(v, 0.0, 1.0)) : 1.0f; };
  if (pbr.baseColorFactor.size() >= 3)
    out.base_color = glm::vec3(unit(pbr.baseColorFactor[0]), unit(pbr.baseColorFactor[1]), unit(pbr.baseColorFactor[2]));
  out.specular = pbr.metallicFactor >= 0.5 ? 0.5f : 0.1f;
  const double rough = std::isfinite(pbr.roughnessFactor) ? std::clamp(pbr.roughnessFactor, 0.0, 1.0) : 1.0;
  const double alpha = std::max(rough * rough, 1e-3);
  out.shininess = static_cast<float>(std::clamp(2.0 / (alpha * alpha) - 2.0, 4.0, 1024.0));
  if (number(m.extensions, "KHR_materials_transmission", "transmissionFactor", 0.0) > 0.0) {
    out.kind = MaterialKind::Glass;
    const double ior = number(m.extensions, "KHR_materials_ior", "ior", 1.5);
    out.ior = std::isfinite(ior) && ior >= 1.0 ? static_cast<float>(std::min(ior, 10.0)) : 1.5f;
  }
  return out;
}

int Converter::material_for(int gltf_material) {
  if (gltf_material < 0) {
    if (default_material_ < 0) {
      Material def;
      def.name = "default";
      def.specular = 0.1f;
      data_.materials.push_back(def);
      default_material_ = static_cast<int>(data_.materials.size()) - 1;
    }
    return default_material_;
  }
  if (static_cast<size_t>(gltf_material) >= model_.materials.size())
    fail("a primitive refers to material " + std::to_string(gltf_material) + ", which does not exist");
  if (auto it = material_map_.find(gltf_material); it != material_map_.end()) return it->second;
  const tinygltf::Material& m = model_.materials[gltf_material];
  Material out = convert_material(m, gltf_material);
  out.base_color_texture = texture_for(m.pbrMetallicRoughness.baseColorTexture.index);
  data_.materials.push_back(out);
  const int index = static_cast<int>(data_.materials.size()) - 1;
  material_map_[gltf_material] = index;
  return index;
}

// ---- geometry -----------------------------------------------------------------------

glm::dmat4 local_transform(const tinygltf::Node& node) {
  if (node.matrix.size() == 16) return glm::make_mat4(node.matrix.data());  // column-major, like glm
  glm::dmat4 m(1.0);
  if (node.translation.size() == 3)
    m = glm::translate(m, glm::dvec3(node.translation[0], node.translation[1], node.translation[2]));
  if (node.rotation.size() == 4)  // glTF stores x, y, z, w; glm's constructor takes w first
    m *= glm::mat4_cast(glm::dquat(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]));
  if (node.scale.size() == 3) m = glm::scale(m, glm::dvec3(node.scale[0], node.scale[1], node.scale[2]));
  return m;
}

// Turns a primitive's index list (or 0..n-1) into triangles for the modes that make them.
std::vector<glm::uvec3> assemble(const std::vector<uint32_t>& idx, int mode) {
  std::vector<glm::uvec3> tris;
  const size_t n = idx.size();
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    tris.reserve(n / 3);
    for (size_t i = 0; i + 2 < n; i += 3) tris.emplace_back(idx[i], idx[i + 1], idx[i + 2]);
  } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
    for (size_t i = 0; i + 2 < n; ++i)  // every other triangle swaps two to keep the winding
      tris.push_back(i % 2 ? glm::uvec3(idx[i + 1], idx[i], idx[i + 2]) : glm::uvec3(idx[i], idx[i + 1], idx[i + 2]));
  } else if (mode == TINYGLTF_MODE_TRIANGLE_FAN) {
    for (size_t i = 1; i + 1 < n; ++i) tris.emplace_back(idx[0], idx[i], idx[i + 1]);
  }
  return tris;
}

void Converter::add_primitive(const tinygltf::Mesh& mesh, int mesh_index, int prim_index, const glm::dmat4& world) {
  const tinygltf::Primitive& prim = mesh.primitives[prim_index];
  const std::string label = "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(prim_index);
  if (prim.extensions.count("KHR_draco_mesh_compression"))
    fail("Draco-compressed glTF is not supported by this build (KHR_draco_mesh_compression)");
  const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
  if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN)
    return;  // points and lines have no surface to trace
  const auto pos_it = prim.attributes.find("POSITION");
  if (pos_it == prim.attributes.end()) fail(label + " has no POSITION attribute");

  // Counted over every instance, before this one's copy is read: a small file that places
  // a big mesh on many nodes is refused before it costs the memory.
  const size_t nv = view(pos_it->second, label + " POSITION").count;
  const size_t corners = prim.indices >= 0 ? view(prim.indices, label + " indices").count : nv;
  budget_.add_triangles(mode == TINYGLTF_MODE_TRIANGLES ? corners / 3 : corners >= 3 ? corners - 2 : 0);
  budget_.add_vertices(nv);
  const std::vector<float> pos = read_floats(pos_it->second, label + " POSITION", 3, false);
  std::vector<uint32_t> idx;
  if (prim.indices >= 0) {
    idx = read_indices(prim.indices, label + " indices");
  } else {
    idx.resize(nv);
    for (size_t i = 0; i < nv; ++i) idx[i] = static_cast<uint32_t>(i);
  }

  TriangleMesh out;
  out.name = mesh.name.empty() ? "mesh " + std::to_string(mesh_index) : mesh.name;
  if (mesh.primitives.size() > 1) out.name += " #" + std::to_string(prim_index);
  out.triangles = assemble(idx, mode);
  // A mirroring transform turns the faces inside out; swapping two corners keeps them facing out.
  if (glm::determinant(glm::dmat3(world)) < 0.0)
    for (glm::uvec3& t : out.triangles) std::swap(t.y, t.z);

  out.positions.resize(nv);
  for (size_t i = 0; i < nv; ++i)
    out.positions[i] = glm::vec3(world * glm::dvec4(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2], 1.0));

  if (const auto it = prim.attributes.find("NORMAL"); it != prim.attributes.end()) {
    const std::vector<float> nrm = read_floats(it->second, label + " NORMAL", 3, false);
    if (nrm.size() != pos.size())
      fail(label + ": NORMAL has " + std::to_string(nrm.size() / 3) + " elements but POSITION has " +
           std::to_string(nv));
    const glm::dmat3 normal_matrix = glm::inverseTranspose(glm::dmat3(world));
    out.normals.resize(nv);
    for (size_t i = 0; i < nv; ++i)  // validate_and_complete normalises (and repairs zero ones)
      out.normals[i] = glm::vec3(normal_matrix * glm::dvec3(nrm[3 * i], nrm[3 * i + 1], nrm[3 * i + 2]));
  }
  // The UV set the base-colour texture names (almost always 0).
  int uv_set = 0;
  if (prim.material >= 0 && static_cast<size_t>(prim.material) < model_.materials.size())
    uv_set = std::max(0, model_.materials[prim.material].pbrMetallicRoughness.baseColorTexture.texCoord);
  const std::string uv_name = "TEXCOORD_" + std::to_string(uv_set);
  if (const auto it = prim.attributes.find(uv_name); it != prim.attributes.end()) {
    const std::vector<float> uv = read_floats(it->second, label + " " + uv_name, 2, true);
    if (uv.size() / 2 != nv)
      fail(label + ": " + uv_name + " has " + std::to_string(uv.size() / 2) + " elements but POSITION has " +
           std::to_string(nv));
    out.uvs.resize(nv);
    for (size_t i = 0; i < nv; ++i) out.uvs[i] = glm::vec2(uv[2 * i], uv[2 * i + 1]);
  }
  out.material = material_for(prim.material);
  data_.meshes.push_back(std::move(out));
}

void Converter::add_mesh(int mesh_index, const glm::dmat4& world) {
  if (mesh_index < 0) return;
  if (static_cast<size_t>(mesh_index) >= model_.meshes.size())
    fail("a node refers to mesh " + std::to_string(mesh_index) + ", which does not exist");
  const tinygltf::Mesh& mesh = model_.meshes[mesh_index];
  for (size_t p = 0; p < mesh.primitives.size(); ++p) add_primitive(mesh, mesh_index, static_cast<int>(p), world);
}

void Converter::visit(int node_index, const glm::dmat4& parent, int depth) {
  if (node_index < 0 || static_cast<size_t>(node_index) >= model_.nodes.size())
    fail("refers to node " + std::to_string(node_index) + ", which does not exist");
  // A valid file visits each node at most once per scene; more means a cycle or a node
  // with several parents (corrupt), which could otherwise recurse forever or blow up.
  if (static_cast<size_t>(depth) > model_.nodes.size() ||
      ++visits_ > model_.nodes.size() * std::max<size_t>(1, model_.scenes.size()))
    fail("the node hierarchy is not a tree (a node is its own ancestor or has several parents)");
  if (depth > kMaxDepth) fail("the node hierarchy is deeper than " + std::to_string(kMaxDepth) + " levels");
  const tinygltf::Node& node = model_.nodes[node_index];
  const glm::dmat4 world = parent * local_transform(node);
  add_mesh(node.mesh, world);
  for (int child : node.children) visit(child, world, depth + 1);
}

SceneData Converter::run() {
  data_.source = path_;
  for (const std::string& ext : model_.extensionsRequired)
    if (ext == "KHR_draco_mesh_compression")
      fail("Draco-compressed glTF is not supported by this build (KHR_draco_mesh_compression)");

  std::vector<int> roots;
  if (model_.defaultScene >= 0 && static_cast<size_t>(model_.defaultScene) < model_.scenes.size()) {
    roots = model_.scenes[model_.defaultScene].nodes;
  } else if (!model_.scenes.empty()) {
    for (const tinygltf::Scene& s : model_.scenes) roots.insert(roots.end(), s.nodes.begin(), s.nodes.end());
  } else {  // no scenes at all: every node nobody lists as a child is a root
    std::vector<bool> is_child(model_.nodes.size(), false);
    for (const tinygltf::Node& n : model_.nodes)
      for (int c : n.children)
        if (c >= 0 && static_cast<size_t>(c) < is_child.size()) is_child[c] = true;
    for (size_t i = 0; i < model_.nodes.size(); ++i)
      if (!is_child[i]) roots.push_back(static_cast<int>(i));
  }
  for (int root : roots) visit(root, glm::dmat4(1.0), 0);
  if (data_.materials.empty()) material_for(-1);  // keeps the "at least one material" invariant
  return std::move(data_);
}

// Whether the file's JSON (the whole .gltf, or a .glb's first chunk) names the Draco extension.
bool mentions_draco(const std::string& path) {
  std::error_code ec;
  const uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) return false;
  std::ifstream in(path, std::ios::binary);
  char head[20] = {};
  in.read(head, sizeof head);
  uint64_t start = 0, size = file_size;
  if (in.gcount() == 20 && std::memcmp(head, "glTF", 4) == 0) {
    uint32_t chunk0 = 0;
    std::memcpy(&chunk0, head + 12, 4);
    start = 20;
    size = std::min<uint64_t>(chunk0, file_size - 20);
  }
  std::string json(static_cast<size_t>(std::min<uint64_t>(size, 64u << 20)), '\0');  // the first 64 MiB
  in.clear();
  in.seekg(static_cast<std::streamoff>(start));
  in.read(json.data(), static_cast<std::streamsize>(json.size()));
  json.resize(static_cast<size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return json.find("KHR_draco_mesh_compression") != std::string::npos;
}

// The folder a glTF file's external resources may come from (LoadOptions::resource_root),
// resolved once; `allowed` false: none.
struct ResourceRoot {
  std::filesystem::path dir;
  bool allowed = false;
};

ResourceRoot resource_root_of(const std::string& path, const LoadOptions& options) {
  const std::string dir = options.resource_root ? *options.resource_root
                                                : std::filesystem::path(path).parent_path().string();
  ResourceRoot root;
  if (options.resource_root && options.resource_root->empty()) return root;
  std::error_code ec;
  root.dir = std::filesystem::canonical(dir.empty() ? "." : dir, ec);
  root.allowed = !ec;
  return root;
}

// The resolved file `p` names, if it is a regular file inside the root.
std::optional<std::filesystem::path> inside_root(const std::string& p, void* user) {
  const auto* root = static_cast<const ResourceRoot*>(user);
  if (!root || !root->allowed || p.empty()) return std::nullopt;
  std::error_code ec;
  const std::filesystem::path file = std::filesystem::canonical(p, ec);
  if (ec || !std::filesystem::is_regular_file(file, ec)) return std::nullopt;
  auto f = file.begin();
  for (auto d = root->dir.begin(); d != root->dir.end(); ++d, ++f)
    if (f == file.end() || *f != *d) return std::nullopt;
  return file;
}

bool resource_exists(const std::string& p, void* user) { return inside_root(p, user).has_value(); }
std::string resource_path(const std::string& p, void*) { return p; }  // no ~ or $VAR expansion

bool read_resource(std::vector<unsigned char>* out, std::string* err, const std::string& p, void* user) {
  const auto file = inside_root(p, user);
  if (!file) {
    if (err) *err += "a buffer or image outside the files this scene may read; ";
    return false;
  }
  std::ifstream in(*file, std::ios::binary);
  out->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return bool(in) || in.eof();
}

bool write_nothing(std::string*, const std::string&, const std::vector<unsigned char>&, void*) { return false; }

// tinygltf decodes every image as it parses; an image's size is read from its header first,
// so a small PNG that says 60000x60000 is refused before a decoder allocates for it.
struct TexelBudget {
  size_t left = 0;
  bool exceeded = false;
};

bool decode_image(tinygltf::Image* image, int index, std::string* err, std::string* warn, int req_width, int req_height,
                  const unsigned char* bytes, int size, TexelBudget* budget);

// An image in a bufferView is decoded after parsing (decode_view_images), once its span is
// checked against its buffer: tinygltf hands the callback a view's span without checking it
// against the buffer's data (a view past a 134-byte buffer read past the heap in stb_image;
// tests/fuzz/corpus/glb/regress-image-view-past-its-buffer.glb).
bool load_image_within(tinygltf::Image* image, int index, std::string* err, std::string* warn, int req_width,
                       int req_height, const unsigned char* bytes, int size, void* user) {
  if (image->bufferView >= 0) return true;
  return decode_image(image, index, err, warn, req_width, req_height, bytes, size, static_cast<TexelBudget*>(user));
}

void decode_view_images(const std::string& path, tinygltf::Model& model, TexelBudget& budget,
                        const LoadOptions& options) {
  for (size_t i = 0; i < model.images.size(); ++i) {
    tinygltf::Image& image = model.images[i];
    if (image.bufferView < 0 || !image.image.empty()) continue;
    const std::string which = "image " + std::to_string(i);
    if (size_t(image.bufferView) >= model.bufferViews.size())
      throw SceneError(path, which + " names a bufferView that does not exist");
    const tinygltf::BufferView& view = model.bufferViews[size_t(image.bufferView)];
    if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size())
      throw SceneError(path, which + "'s bufferView names a buffer that does not exist");
    const std::vector<unsigned char>& data = model.buffers[size_t(view.buffer)].data;
    if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset ||
        view.byteLength > size_t(std::numeric_limits<int>::max()))
      throw SceneError(path, which + "'s bufferView reaches past the end of its buffer");
    std::string err, warn;
    if (!decode_image(&image, int(i), &err, &warn, 0, 0, data.data() + view.byteOffset, int(view.byteLength), &budget)) {
      if (budget.exceeded)
        throw SceneError(path, "its textures hold more than " + std::to_string(options.max_texture_pixels) +
                                   " pixels together, over the limit (--max-texture-pixels)");
      throw SceneError(path, "cannot decode " + which, "tinygltf: " + one_line(err));
    }
  }
}

bool decode_image(tinygltf::Image* image, int index, std::string* err, std::string* warn, int req_width, int req_height,
                  const unsigned char* bytes, int size, TexelBudget* budget) {
  int w = 0, h = 0, comp = 0;
  if (stbi_info_from_memory(bytes, size, &w, &h, &comp) && w > 0 && h > 0) {
    const size_t texels = size_t(w) * size_t(h);
    if (texels > budget->left) {
      budget->exceeded = true;
      if (err) *err += "image " + std::to_string(index) + " is " + std::to_string(w) + "x" + std::to_string(h) + "; ";
      return false;
    }
    budget->left -= texels;
  }
  return tinygltf::LoadImageData(image, index, err, warn, req_width, req_height, bytes, size, nullptr);
}

std::vector<unsigned char> read_whole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SceneError(path, "cannot open the file");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.size() > std::numeric_limits<unsigned>::max()) throw SceneError(path, "the file is over 4 GiB");
  return bytes;
}

}  // namespace

SceneData load_gltf(const std::string& path, const LoadOptions& options, const LoadProgress& progress) {
  auto start = Clock::now();
  tinygltf::Model model;
  tinygltf::TinyGLTF reader;
  std::string err, warn;
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  // The file itself is read here; tinygltf reads only what it names, through callbacks that
  // keep to the resource root (a URI of "../../../../etc/hostname" reads nothing).
  const std::vector<unsigned char> bytes = read_whole(path);
  ResourceRoot root = resource_root_of(path, options);
  reader.SetFsCallbacks(tinygltf::FsCallbacks{&resource_exists, &resource_path, &read_resource, &write_nothing, &root});
  TexelBudget texels{options.max_texture_pixels};
  reader.SetImageLoader(&load_image_within, &texels);
  const std::string base_dir = std::filesystem::path(path).parent_path().string();
  const bool ok =
      ext == ".glb"
          ? reader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), unsigned(bytes.size()), base_dir)
          : reader.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(bytes.data()),
                                       unsigned(bytes.size()), base_dir);
  if (!ok && texels.exceeded)
    throw SceneError(path, "its textures hold more than " + std::to_string(options.max_texture_pixels) +
                               " pixels together, over the limit (--max-texture-pixels)", "tinygltf: " + one_line(err));
  if (!ok) {
    // tinygltf fails on Draco files before we see the extension: say why, not "invalid bufferView".
    if (mentions_draco(path))
      throw SceneError(path, "Draco-compressed glTF is not supported by this build (KHR_draco_mesh_compression)",
                       "tinygltf: " + one_line(err));
    std::string detail = err.empty() ? "tinygltf gave no reason" : "tinygltf: " + one_line(err);
    if (!warn.empty()) detail += "; warnings: " + one_line(warn);
    throw SceneError(path,
                     "cannot read as glTF (truncated, corrupt, not a glTF file, or a buffer or image it names "
                     "outside the files it may read)",
                     detail);
  }
  decode_view_images(path, model, texels, options);
  if (progress) progress({"read", ms_since(start)});

  start = Clock::now();
  SceneData data = Converter(path, model, options).run();
  if (progress) progress({"convert", ms_since(start)});
  return data;
}

}  // namespace hardline
