// The file loaders (OpenMesh formats and glTF) on small files the tests write themselves,
// the error for each kind of broken input, and the shared real-world files when present.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "scene/load_scene.h"
#include "test_support.h"

namespace hardline {
namespace {

using ::testing::HasSubstr;
using test::ScratchDir;
using test::write_text;

using test::scene_error;

std::string load_error(const std::string& path, const LoadOptions& options = {}) {
  return scene_error([&] { load_scene(path, options); });
}

void expect_unit_normals(const TriangleMesh& m) {
  ASSERT_EQ(m.normals.size(), m.positions.size());
  for (const glm::vec3& n : m.normals) EXPECT_NEAR(glm::length(n), 1.0f, 1e-4f);
}

// Outward-facing means: each vertex normal points away from the (convex) mesh's centroid.
void expect_outward_normals(const TriangleMesh& m) {
  glm::vec3 c(0.0f);
  for (const glm::vec3& p : m.positions) c += p;
  c /= float(m.positions.size());
  for (size_t i = 0; i < m.positions.size(); ++i) EXPECT_GT(glm::dot(m.normals[i], m.positions[i] - c), 0.0f) << i;
}

// ---- small files ------------------------------------------------------------------------

// A unit cube as 6 quads, so the loaders must triangulate (12 triangles, 8 vertices).
const char* kCubeVertices = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n";
const int kCubeQuads[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};

std::string cube_ply_ascii() {
  std::string s =
      "ply\nformat ascii 1.0\ncomment a cube\nelement vertex 8\nproperty float x\nproperty float y\n"
      "property float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n";
  s += kCubeVertices;
  for (const auto& q : kCubeQuads)
    s += "4 " + std::to_string(q[0]) + " " + std::to_string(q[1]) + " " + std::to_string(q[2]) + " " +
         std::to_string(q[3]) + "\n";
  return s;
}

std::string cube_obj() {
  std::string s = "# a cube\n";
  for (const char* line = kCubeVertices; *line;) {
    const char* eol = std::strchr(line, '\n');
    s += "v " + std::string(line, eol) + "\n";
    line = eol + 1;
  }
  for (const auto& q : kCubeQuads)
    s += "f " + std::to_string(q[0] + 1) + " " + std::to_string(q[1] + 1) + " " + std::to_string(q[2] + 1) + " " +
         std::to_string(q[3] + 1) + "\n";
  return s;
}

// The tetrahedron (0,0,0) (1,0,0) (0,1,0) (0,0,1), faces wound outward.
const float kTetra[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const uint16_t kTetraFaces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};

template <typename T>
void append(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof value);
}

std::string tetra_ply_binary(float first_x = 0.0f) {
  std::string s =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 3; ++k) append(s, i == 0 && k == 0 ? first_x : kTetra[i][k]);
  for (const auto& f : kTetraFaces) {
    append(s, uint8_t(3));
    for (int k = 0; k < 3; ++k) append(s, int32_t(f[k]));
  }
  return s;
}

std::string tetra_off() {
  std::string s = "OFF\n4 4 6\n";
  for (const auto& v : kTetra) s += std::to_string(v[0]) + " " + std::to_string(v[1]) + " " + std::to_string(v[2]) + "\n";
  for (const auto& f : kTetraFaces) s += "3 " + std::to_string(f[0]) + " " + std::to_string(f[1]) + " " + std::to_string(f[2]) + "\n";
  return s;
}

glm::vec3 tetra_vertex(int i) { return {kTetra[i][0], kTetra[i][1], kTetra[i][2]}; }

glm::vec3 face_normal(const uint16_t* f) {
  return glm::normalize(glm::cross(tetra_vertex(f[1]) - tetra_vertex(f[0]), tetra_vertex(f[2]) - tetra_vertex(f[0])));
}

std::string tetra_stl_ascii() {
  std::string s = "solid tetra\n";
  for (const auto& f : kTetraFaces) {
    const glm::vec3 n = face_normal(f);
    s += "  facet normal " + std::to_string(n.x) + " " + std::to_string(n.y) + " " + std::to_string(n.z) + "\n";
    s += "    outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const glm::vec3 p = tetra_vertex(f[k]);
      s += "      vertex " + std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + "\n";
    }
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid tetra\n";
}

std::string tetra_stl_binary() {
  std::string s(80, ' ');
  s.replace(0, 12, "binary tetra");
  append(s, uint32_t(4));
  for (const auto& f : kTetraFaces) {
    const glm::vec3 n = face_normal(f);
    append(s, n);
    for (int k = 0; k < 3; ++k) append(s, tetra_vertex(f[k]));
    append(s, uint16_t(0));
  }
  return s;
}

// ---- glTF files -------------------------------------------------------------------------

std::string base64(const std::string& bytes) {
  static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t n = uint8_t(bytes[i]) << 16;
    if (i + 1 < bytes.size()) n |= uint8_t(bytes[i + 1]) << 8;
    if (i + 2 < bytes.size()) n |= uint8_t(bytes[i + 2]);
    out += digits[(n >> 18) & 63];
    out += digits[(n >> 12) & 63];
    out += i + 1 < bytes.size() ? digits[(n >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? digits[n & 63] : '=';
  }
  return out;
}

struct GltfSpec {
  bool normals = false;            // give NORMAL = (1,0,0) everywhere
  uint16_t bad_index = 0;          // non-zero: replaces the last index
  size_t position_count = 4;       // > 4 points the POSITION accessor past its data
  bool textured = false;           // material 0 gets a 2x2 BMP base-colour texture and UVs
};

// A 2x2 24-bit BMP (rows stored bottom-up, BGR): top row red (255,0,0) and grey (128,128,128),
// bottom row black and white.
std::string bmp_2x2() {
  const uint8_t rows[2][2][3] = {{{0, 0, 0}, {255, 255, 255}}, {{255, 0, 0}, {128, 128, 128}}};  // bottom, top (RGB)
  std::string px;
  for (const auto& row : rows) {
    for (const auto& c : row) px += {char(c[2]), char(c[1]), char(c[0])};
    px += std::string(2, '\0');  // rows pad to 4 bytes
  }
  std::string out = "BM";
  append(out, uint32_t(14 + 40 + px.size()));
  append(out, uint32_t(0));
  append(out, uint32_t(14 + 40));
  append(out, uint32_t(40));
  append(out, int32_t(2));
  append(out, int32_t(2));
  append(out, uint16_t(1));
  append(out, uint16_t(24));
  append(out, uint32_t(0));
  append(out, uint32_t(px.size()));
  for (int i = 0; i < 4; ++i) append(out, uint32_t(0));
  return out + px;
}

// A tetrahedron under a 2-level hierarchy: root translates by (10,0,0); its child turns 90
// degrees about +Z and scales by 2. Primitive 0 has a plain coloured material, primitive 1
// (the same geometry) a glass one, so one file covers transform, normals and materials.
nlohmann::json tetra_gltf(const GltfSpec& spec, std::string& bin) {
  bin.clear();
  for (const auto& v : kTetra)
    for (float c : v) append(bin, c);
  const size_t normals_offset = bin.size();
  if (spec.normals)
    for (int i = 0; i < 4; ++i) append(bin, glm::vec3(1.0f, 0.0f, 0.0f));
  const size_t uv_offset = bin.size();
  if (spec.textured)
    for (const auto& v : kTetra) append(bin, glm::vec2(v[0], v[1]));
  const size_t indices_offset = bin.size();
  for (int f = 0; f < 4; ++f)
    for (int k = 0; k < 3; ++k) append(bin, uint16_t(spec.bad_index && f == 3 && k == 2 ? spec.bad_index : kTetraFaces[f][k]));
  while (bin.size() % 4) bin.push_back('\0');

  using nlohmann::json;
  json attributes = {{"POSITION", 0}};
  json accessors = json::array();
  accessors.push_back({{"bufferView", 0}, {"componentType", 5126}, {"count", spec.position_count}, {"type", "VEC3"},
                       {"min", {0, 0, 0}}, {"max", {1, 1, 1}}});
  accessors.push_back({{"bufferView", 1}, {"componentType", 5123}, {"count", 12}, {"type", "SCALAR"}});
  json views = json::array();
  views.push_back({{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 48}});
  views.push_back({{"buffer", 0}, {"byteOffset", indices_offset}, {"byteLength", 24}});
  if (spec.normals) {
    views.push_back({{"buffer", 0}, {"byteOffset", normals_offset}, {"byteLength", 48}});
    accessors.push_back({{"bufferView", 2}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"}});
    attributes["NORMAL"] = 2;
  }
  if (spec.textured) {
    views.push_back({{"buffer", 0}, {"byteOffset", uv_offset}, {"byteLength", 32}});
    accessors.push_back({{"bufferView", views.size() - 1}, {"componentType", 5126}, {"count", 4}, {"type", "VEC2"}});
    attributes["TEXCOORD_0"] = accessors.size() - 1;
  }
  const double s45 = std::sqrt(0.5);
  json j{
      {"asset", {{"version", "2.0"}}},
      {"extensionsUsed", {"KHR_materials_transmission", "KHR_materials_ior"}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes",
       {{{"name", "root"}, {"translation", {10, 0, 0}}, {"children", {1}}},
        {{"name", "leaf"}, {"rotation", {0, 0, s45, s45}}, {"scale", {2, 2, 2}}, {"mesh", 0}}}},
      {"meshes",
       {{{"name", "tetra"},
         {"primitives",
          {{{"attributes", attributes}, {"indices", 1}, {"material", 0}, {"mode", 4}},
           {{"attributes", attributes}, {"indices", 1}, {"material", 1}}}}}}},
      {"materials",
       {{{"name", "blue"}, {"pbrMetallicRoughness", {{"baseColorFactor", {0.2, 0.4, 0.6, 1.0}}, {"metallicFactor", 0.0}}}},
        {{"name", "glass"},
         {"extensions",
          {{"KHR_materials_transmission", {{"transmissionFactor", 1.0}}}, {"KHR_materials_ior", {{"ior", 1.33}}}}}}}},
      {"accessors", accessors},
      {"bufferViews", views},
      {"buffers", {{{"byteLength", bin.size()}}}},
  };
  if (spec.textured) {
    j["images"] = {{{"uri", "data:image/bmp;base64," + base64(bmp_2x2())}}};
    j["textures"] = {{{"source", 0}}};
    j["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", 0}};
  }
  return j;
}

std::string tetra_gltf_text(const GltfSpec& spec = {}) {
  std::string bin;
  nlohmann::json j = tetra_gltf(spec, bin);
  j["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64(bin);
  return j.dump();
}

// The binary container: 12-byte header, a JSON chunk, a BIN chunk (each 4-byte aligned).
std::string tetra_glb(const GltfSpec& spec = {}) {
  std::string bin;
  std::string json = tetra_gltf(spec, bin).dump();
  while (json.size() % 4) json.push_back(' ');
  std::string out = "glTF";
  append(out, uint32_t(2));
  append(out, uint32_t(12 + 8 + json.size() + 8 + bin.size()));
  append(out, uint32_t(json.size()));
  append(out, uint32_t(0x4E4F534A));  // "JSON"
  out += json;
  append(out, uint32_t(bin.size()));
  append(out, uint32_t(0x004E4942));  // "BIN\0"
  return out + bin;
}

// Vertex 1 of the tetrahedron, (1,0,0): scaled to (2,0,0), turned to (0,2,0), moved to (10,2,0).
void expect_tetra_transformed(const SceneData& d) {
  ASSERT_EQ(d.meshes.size(), 2u);
  const TriangleMesh& m = d.meshes[0];
  ASSERT_EQ(m.positions.size(), 4u);
  EXPECT_NEAR(m.positions[0].x, 10.0f, 1e-5f);
  EXPECT_NEAR(m.positions[1].x, 10.0f, 1e-5f);
  EXPECT_NEAR(m.positions[1].y, 2.0f, 1e-5f);
  EXPECT_NEAR(m.positions[1].z, 0.0f, 1e-5f);
  EXPECT_NEAR(m.positions[3].z, 2.0f, 1e-5f);
  EXPECT_EQ(m.triangles.size(), 4u);
}

// ---- OpenMesh formats -------------------------------------------------------------------

void expect_openmesh_cube(const SceneData& d, const std::string& name) {
  ASSERT_EQ(d.meshes.size(), 1u);
  EXPECT_EQ(d.meshes[0].name, name);
  EXPECT_EQ(d.triangle_count(), 12u);
  EXPECT_EQ(d.vertex_count(), 8u);
  ASSERT_EQ(d.materials.size(), 1u);
  EXPECT_NEAR(d.materials[0].base_color.r, 0.8f, 1e-6f);
  expect_unit_normals(d.meshes[0]);
  expect_outward_normals(d.meshes[0]);
  const Bounds b = d.bounds();
  EXPECT_EQ(b.lo, glm::vec3(0.0f));
  EXPECT_EQ(b.hi, glm::vec3(1.0f));
}

void expect_openmesh_tetra(const SceneData& d) {
  ASSERT_EQ(d.meshes.size(), 1u);
  EXPECT_EQ(d.triangle_count(), 4u);
  EXPECT_EQ(d.vertex_count(), 4u);
  expect_unit_normals(d.meshes[0]);
  expect_outward_normals(d.meshes[0]);
}

TEST(OpenMeshLoader, AsciiPlyCubeOfQuadsIsTriangulated) {
  ScratchDir dir("ply");
  write_text(dir.file("cube.ply"), cube_ply_ascii());
  expect_openmesh_cube(load_scene(dir.file("cube.ply")), "cube");
}

TEST(OpenMeshLoader, BinaryPlyTetrahedron) {
  ScratchDir dir("ply");
  write_text(dir.file("tetra.ply"), tetra_ply_binary());
  expect_openmesh_tetra(load_scene(dir.file("tetra.ply")));
}

TEST(OpenMeshLoader, ObjCubeOfQuadsIsTriangulated) {
  ScratchDir dir("obj");
  write_text(dir.file("box.OBJ"), cube_obj());  // the extension is matched case-insensitively
  expect_openmesh_cube(load_scene(dir.file("box.OBJ")), "box");
}

TEST(OpenMeshLoader, OffTetrahedron) {
  ScratchDir dir("off");
  write_text(dir.file("tetra.off"), tetra_off());
  expect_openmesh_tetra(load_scene(dir.file("tetra.off")));
}

TEST(OpenMeshLoader, AsciiStlTetrahedronSharesVertices) {
  ScratchDir dir("stl");
  write_text(dir.file("tetra.stl"), tetra_stl_ascii());
  expect_openmesh_tetra(load_scene(dir.file("tetra.stl")));
}

TEST(OpenMeshLoader, BinaryStlTetrahedron) {
  ScratchDir dir("stl");
  write_text(dir.file("tetra.stl"), tetra_stl_binary());
  expect_openmesh_tetra(load_scene(dir.file("tetra.stl")));
}

TEST(OpenMeshLoader, PlyNormalsFromTheFileAreKeptAndNormalised) {
  ScratchDir dir("ply");
  write_text(dir.file("tri.ply"),
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "property float nx\nproperty float ny\nproperty float nz\nelement face 1\n"
             "property list uchar int vertex_indices\nend_header\n"
             "0 0 0 0 0 2\n1 0 0 0 3 0\n0 1 0 0 0 0\n3 0 1 2\n");
  const SceneData d = load_scene(dir.file("tri.ply"));
  const TriangleMesh& m = d.meshes.at(0);
  expect_unit_normals(m);
  EXPECT_EQ(m.normals[0], glm::vec3(0, 0, 1));  // given, normalised
  EXPECT_EQ(m.normals[1], glm::vec3(0, 1, 0));  // given, normalised
  EXPECT_EQ(m.normals[2], glm::vec3(0, 0, 1));  // zero in the file: computed from the face
}

TEST(OpenMeshLoader, ReportsReadConvertAndValidateSteps) {
  ScratchDir dir("ply");
  write_text(dir.file("cube.ply"), cube_ply_ascii());
  std::vector<std::string> steps;
  load_scene(dir.file("cube.ply"), {}, [&](const LoadStep& s) {
    EXPECT_GE(s.ms, 0.0);
    steps.push_back(s.name);
  });
  EXPECT_EQ(steps, (std::vector<std::string>{"read", "convert", "validate"}));
}

// ---- glTF -------------------------------------------------------------------------------

TEST(GltfLoader, HierarchyTransformsComposeRootToLeaf) {
  ScratchDir dir("gltf");
  write_text(dir.file("tetra.gltf"), tetra_gltf_text());
  const SceneData d = load_scene(dir.file("tetra.gltf"));
  expect_tetra_transformed(d);
  EXPECT_EQ(d.meshes[0].name, "tetra #0");
}

TEST(GltfLoader, MissingNormalsAreComputedUnitAndOutward) {
  ScratchDir dir("gltf");
  write_text(dir.file("tetra.gltf"), tetra_gltf_text());
  const SceneData d = load_scene(dir.file("tetra.gltf"));
  for (const TriangleMesh& m : d.meshes) {
    expect_unit_normals(m);
    expect_outward_normals(m);
  }
  // The corner at the origin touches three axis faces equally: its normal is -(1,1,1)/sqrt 3,
  // turned by the node's 90 degrees about Z into (1,-1,-1)/sqrt 3.
  const glm::vec3 n0 = d.meshes[0].normals[0];
  EXPECT_NEAR(n0.x, 1.0f / std::sqrt(3.0f), 1e-5f);
  EXPECT_NEAR(n0.y, -1.0f / std::sqrt(3.0f), 1e-5f);
  EXPECT_NEAR(n0.z, -1.0f / std::sqrt(3.0f), 1e-5f);
}

TEST(GltfLoader, GivenNormalsAreTransformedByTheNodeRotation) {
  ScratchDir dir("gltf");
  write_text(dir.file("tetra.gltf"), tetra_gltf_text({.normals = true}));
  const SceneData d = load_scene(dir.file("tetra.gltf"));
  for (const glm::vec3& n : d.meshes[0].normals) {  // (1,0,0) turned 90 degrees about Z
    EXPECT_NEAR(n.x, 0.0f, 1e-5f);
    EXPECT_NEAR(n.y, 1.0f, 1e-5f);
    EXPECT_NEAR(n.z, 0.0f, 1e-5f);
  }
}

TEST(GltfLoader, BaseColorFactorAndTransmissionBecomeMaterials) {
  ScratchDir dir("gltf");
  write_text(dir.file("tetra.gltf"), tetra_gltf_text());
  const SceneData d = load_scene(dir.file("tetra.gltf"));
  ASSERT_EQ(d.materials.size(), 2u);
  const Material& blue = d.materials.at(d.meshes[0].material);
  EXPECT_EQ(blue.kind, MaterialKind::Opaque);
  EXPECT_NEAR(blue.base_color.r, 0.2f, 1e-6f);
  EXPECT_NEAR(blue.base_color.g, 0.4f, 1e-6f);
  EXPECT_NEAR(blue.base_color.b, 0.6f, 1e-6f);
  EXPECT_EQ(blue.base_color_texture, -1);
  const Material& glass = d.materials.at(d.meshes[1].material);
  EXPECT_EQ(glass.kind, MaterialKind::Glass);
  EXPECT_NEAR(glass.ior, 1.33f, 1e-6f);
}

TEST(GltfLoader, BaseColorTextureIsDecodedToLinearTopRowFirst) {
  ScratchDir dir("gltf");
  write_text(dir.file("tex.gltf"), tetra_gltf_text({.textured = true}));
  const SceneData d = load_scene(dir.file("tex.gltf"));
  const Material& m = d.materials.at(d.meshes.at(0).material);
  ASSERT_EQ(m.base_color_texture, 0);
  ASSERT_EQ(d.textures.size(), 1u);
  const Texture& t = d.textures[0];
  ASSERT_EQ(t.width, 2);
  ASSERT_EQ(t.height, 2);
  ASSERT_EQ(t.rgb.size(), 12u);
  const float grey = std::pow((128.0f / 255.0f + 0.055f) / 1.055f, 2.4f);  // sRGB 128 -> 0.2159 linear
  const std::vector<float> expected = {1, 0, 0, grey, grey, grey, 0, 0, 0, 1, 1, 1};
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_NEAR(t.rgb[i], expected[i], 1e-5f) << i;
  EXPECT_EQ(d.meshes[0].uvs.size(), 4u);
  EXPECT_EQ(d.meshes[0].uvs[1], glm::vec2(1.0f, 0.0f));
}

TEST(GltfLoader, GlbContainerLoadsLikeTheJsonForm) {
  ScratchDir dir("glb");
  write_text(dir.file("tetra.glb"), tetra_glb());
  write_text(dir.file("tetra.gltf"), tetra_gltf_text());
  const SceneData glb = load_scene(dir.file("tetra.glb"));
  const SceneData gltf = load_scene(dir.file("tetra.gltf"));
  expect_tetra_transformed(glb);
  EXPECT_EQ(glb.meshes[1].positions, gltf.meshes[1].positions);
  EXPECT_EQ(glb.meshes[1].triangles, gltf.meshes[1].triangles);
}

TEST(GltfLoader, ReportsReadConvertAndValidateSteps) {
  ScratchDir dir("glb");
  write_text(dir.file("tetra.glb"), tetra_glb());
  std::vector<std::string> steps;
  load_scene(dir.file("tetra.glb"), {}, [&](const LoadStep& s) { steps.push_back(s.name); });
  EXPECT_EQ(steps, (std::vector<std::string>{"read", "convert", "validate"}));
}

// ---- determinism ------------------------------------------------------------------------

void expect_same(const SceneData& a, const SceneData& b) {
  EXPECT_EQ(a.source, b.source);
  ASSERT_EQ(a.meshes.size(), b.meshes.size());
  for (size_t i = 0; i < a.meshes.size(); ++i) {
    EXPECT_EQ(a.meshes[i].name, b.meshes[i].name);
    EXPECT_EQ(a.meshes[i].positions, b.meshes[i].positions);
    EXPECT_EQ(a.meshes[i].normals, b.meshes[i].normals);
    EXPECT_EQ(a.meshes[i].uvs, b.meshes[i].uvs);
    EXPECT_EQ(a.meshes[i].triangles, b.meshes[i].triangles);
    EXPECT_EQ(a.meshes[i].material, b.meshes[i].material);
  }
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (size_t i = 0; i < a.materials.size(); ++i) {
    EXPECT_EQ(a.materials[i].name, b.materials[i].name);
    EXPECT_EQ(a.materials[i].kind, b.materials[i].kind);
    EXPECT_EQ(a.materials[i].base_color, b.materials[i].base_color);
    EXPECT_EQ(a.materials[i].base_color_texture, b.materials[i].base_color_texture);
    EXPECT_EQ(a.materials[i].specular, b.materials[i].specular);
    EXPECT_EQ(a.materials[i].shininess, b.materials[i].shininess);
    EXPECT_EQ(a.materials[i].ior, b.materials[i].ior);
  }
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (size_t i = 0; i < a.textures.size(); ++i) {
    EXPECT_EQ(a.textures[i].width, b.textures[i].width);
    EXPECT_EQ(a.textures[i].height, b.textures[i].height);
    EXPECT_TRUE(a.textures[i].rgb == b.textures[i].rgb);
  }
}

TEST(SceneLoading, SameFileTwiceGivesIdenticalSceneData) {
  ScratchDir dir("det");
  write_text(dir.file("tetra.gltf"), tetra_gltf_text());
  write_text(dir.file("cube.obj"), cube_obj());
  expect_same(load_scene(dir.file("tetra.gltf")), load_scene(dir.file("tetra.gltf")));
  expect_same(load_scene(dir.file("cube.obj")), load_scene(dir.file("cube.obj")));
}

// ---- broken inputs: each names the file and the problem ----------------------------------

TEST(SceneErrors, MissingFile) {
  ScratchDir dir("err");
  const std::string path = dir.file("nothing-here.ply");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("file not found"));
}

TEST(SceneErrors, Directory) {
  ScratchDir dir("err");
  const std::string msg = load_error(dir.path().string());
  EXPECT_THAT(msg, HasSubstr(dir.path().string()));
  EXPECT_THAT(msg, HasSubstr("directory"));
}

TEST(SceneErrors, UnknownExtension) {
  ScratchDir dir("err");
  write_text(dir.file("mesh.xyz"), "1 2 3\n");
  const std::string msg = load_error(dir.file("mesh.xyz"));
  EXPECT_THAT(msg, HasSubstr(dir.file("mesh.xyz")));
  EXPECT_THAT(msg, HasSubstr("unsupported file type '.xyz'"));
  EXPECT_THAT(msg, HasSubstr(".gltf"));  // lists what is supported
}

TEST(SceneErrors, UnknownBuiltin) {
  const std::string msg = load_error("builtin:nope");
  EXPECT_THAT(msg, HasSubstr("builtin:nope"));
  EXPECT_THAT(msg, HasSubstr("unknown builtin scene; available: default"));
}

TEST(SceneErrors, TruncatedAsciiPly) {
  ScratchDir dir("err");
  const std::string path = dir.file("short.ply");
  write_text(path,
             "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("truncated: header declares 8 vertices, file has 3"));
}

TEST(SceneErrors, TruncatedBinaryPly) {
  ScratchDir dir("err");
  const std::string path = dir.file("short.ply");
  const std::string full = tetra_ply_binary();
  write_text(path, full.substr(0, full.size() - 20));  // the last faces are cut off
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("truncated: header declares 4 faces, file has 2"));
}

TEST(SceneErrors, GarbageWithPlyExtension) {
  ScratchDir dir("err");
  const std::string path = dir.file("noise.ply");
  std::string noise;
  for (uint32_t i = 0, x = 12345; i < 4000; ++i) noise.push_back(char((x = x * 1664525u + 1013904223u) >> 24));
  write_text(path, noise);
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("cannot read as PLY"));
}

TEST(SceneErrors, PlyWithOnlyVertices) {
  ScratchDir dir("err");
  const std::string path = dir.file("points.ply");
  write_text(path, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "end_header\n0 0 0\n1 0 0\n0 1 0\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("no triangles"));
}

TEST(SceneErrors, ObjWithOnlyVertices) {
  ScratchDir dir("err");
  const std::string path = dir.file("points.obj");
  write_text(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("no triangles"));
}

TEST(SceneErrors, NanVertexInObj) {
  ScratchDir dir("err");
  const std::string path = dir.file("nan.obj");
  write_text(path, "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("vertex 1 (line 2) is not finite"));
}

TEST(SceneErrors, NanVertexInAsciiPly) {
  ScratchDir dir("err");
  const std::string path = dir.file("nan.ply");
  write_text(path, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("vertex 1 is not finite"));
}

TEST(SceneErrors, NanVertexInBinaryPly) {
  ScratchDir dir("err");
  const std::string path = dir.file("nan.ply");
  write_text(path, tetra_ply_binary(std::numeric_limits<float>::quiet_NaN()));
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("vertex 0 is not finite"));
}

TEST(SceneErrors, ObjFaceIndexOutOfRange) {
  ScratchDir dir("err");
  const std::string path = dir.file("bad.obj");
  write_text(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 99\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("line 5: face refers to vertex 99 but the file has 3 vertices"));
}

TEST(SceneErrors, PlyFaceIndexOutOfRange) {
  ScratchDir dir("err");
  const std::string path = dir.file("bad.ply");
  write_text(path, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("face 0 refers to vertex 7 but the file has 3 vertices"));
}

TEST(SceneErrors, OffFaceIndexOutOfRange) {
  ScratchDir dir("err");
  const std::string path = dir.file("bad.off");
  write_text(path, "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 9\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("face 1 refers to vertex 9 but the file has 3 vertices"));
}

TEST(SceneErrors, OffCountsOnTheKeywordLineAreNamedNotCalledTruncated) {
  ScratchDir dir("offinline");
  write_text(dir.file("inline.off"), "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(load_error(dir.file("inline.off")), HasSubstr("counts on the OFF line itself are not supported"));
}

TEST(SceneErrors, TruncatedOff) {
  ScratchDir dir("err");
  const std::string path = dir.file("short.off");
  write_text(path, "OFF\n8 4 6\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n");
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("truncated: header declares 8 vertices, file has 4"));
}

TEST(SceneErrors, GltfIndexOutOfRange) {
  ScratchDir dir("err");
  const std::string path = dir.file("bad.gltf");
  write_text(path, tetra_gltf_text({.bad_index = 99}));
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("mesh 'tetra #0': triangle 3 refers to vertex 99 but the mesh has 4 vertices"));
}

TEST(SceneErrors, GltfAccessorPastItsBuffer) {
  ScratchDir dir("err");
  const std::string path = dir.file("bad.gltf");
  write_text(path, tetra_gltf_text({.position_count = 1000}));
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("POSITION (accessor 0): 1000 elements from byte 0 lie past the end of bufferView 0"));
}

TEST(SceneErrors, GltfNodeCycle) {
  ScratchDir dir("err");
  const std::string path = dir.file("cycle.gltf");
  std::string bin;
  nlohmann::json j = tetra_gltf({}, bin);
  j["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64(bin);
  j["nodes"][1]["children"] = {0};  // the leaf lists the root as its child
  write_text(path, j.dump());
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("the node hierarchy is not a tree"));
}

TEST(SceneErrors, GarbageGlb) {
  ScratchDir dir("err");
  const std::string path = dir.file("noise.glb");
  write_text(path, std::string(1000, '\x5a'));
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("cannot read as glTF"));
}

TEST(SceneErrors, TruncatedGlb) {
  ScratchDir dir("err");
  const std::string path = dir.file("half.glb");
  const std::string full = tetra_glb();
  write_text(path, full.substr(0, full.size() / 2));
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("truncated"));
}

TEST(SceneErrors, TruncatedBinaryStl) {
  ScratchDir dir("err");
  const std::string path = dir.file("short.stl");
  const std::string full = tetra_stl_binary();
  write_text(path, full.substr(0, full.size() - 60));
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("truncated: header declares 4 triangles, file has 2"));
}

TEST(SceneErrors, TriangleLimit) {
  ScratchDir dir("err");
  write_text(dir.file("quad.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
  write_text(dir.file("cube.ply"), cube_ply_ascii());
  write_text(dir.file("tetra.gltf"), tetra_gltf_text());
  const LoadOptions one{.max_triangles = 1};
  for (const char* name : {"quad.obj", "cube.ply", "tetra.gltf"}) {
    const std::string msg = load_error(dir.file(name), one);
    EXPECT_THAT(msg, HasSubstr(dir.file(name)));
    EXPECT_THAT(msg, HasSubstr("over the limit of 1"));
    EXPECT_THAT(msg, HasSubstr("--max-triangles"));
  }
  EXPECT_NO_THROW(load_scene(dir.file("quad.obj"), LoadOptions{.max_triangles = 2}));
}

// ---- hostile files: what a small file may make the loader allocate (issue #25) ----------

// One polygon of `corners` corners around a circle, as PLY, OBJ and ASCII OFF.
std::string fan_points(int corners, const char* prefix) {
  std::string s;
  for (int i = 0; i < corners; ++i) {
    s += prefix;
    s += std::to_string(std::cos(i * 0.01));
    s += ' ';
    s += std::to_string(std::sin(i * 0.01));
    s += " 0\n";
  }
  return s;
}
std::string fan_face(int corners, int first) {
  std::string s;
  for (int i = 0; i < corners; ++i) {
    s += ' ';
    s += std::to_string(first + i);
  }
  return s + "\n";
}
std::string fan_ply(int corners) {
  return "ply\nformat ascii 1.0\nelement vertex " + std::to_string(corners) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face 1\n"
         "property list int int vertex_indices\nend_header\n" +
         fan_points(corners, "") + std::to_string(corners) + fan_face(corners, 0);
}
std::string fan_obj(int corners) { return fan_points(corners, "v ") + "f" + fan_face(corners, 1); }
std::string fan_off(int corners) {
  return "OFF\n" + std::to_string(corners) + " 1 0\n" + fan_points(corners, "") + std::to_string(corners) +
         fan_face(corners, 0);
}

TEST(HostileFiles, APolygonCountsAsItsFanOfTrianglesBeforeItIsRead) {
  ScratchDir dir("fan");
  write_text(dir.file("fan.ply"), fan_ply(600));
  write_text(dir.file("fan.obj"), fan_obj(600));
  write_text(dir.file("fan.off"), fan_off(600));
  LoadOptions limits;
  limits.max_triangles = 500;  // one face declared, 598 triangles once split
  for (const char* name : {"fan.ply", "fan.obj", "fan.off"}) {
    const std::string msg = load_error(dir.file(name), limits);
    EXPECT_THAT(msg, HasSubstr("polygons split into fans")) << name;
    EXPECT_THAT(msg, HasSubstr("--max-triangles")) << name;
  }
  limits.max_triangles = 598;
  EXPECT_EQ(load_scene(dir.file("fan.ply"), limits).triangle_count(), 598u);
}

TEST(HostileFiles, VerticesPastTheLimitAreRefusedInEveryFormat) {
  ScratchDir dir("verts");
  write_text(dir.file("fan.ply"), fan_ply(600));
  write_text(dir.file("fan.obj"), fan_obj(600));
  write_text(dir.file("fan.off"), fan_off(600));
  LoadOptions limits;
  limits.max_vertices = 599;
  for (const char* name : {"fan.ply", "fan.obj", "fan.off"})
    EXPECT_THAT(load_error(dir.file(name), limits), HasSubstr("over the limit of 599 (--max-vertices)")) << name;
}

TEST(HostileFiles, APlyElementOfNoBytesCannotSpinTheScan) {
  ScratchDir dir("spin");
  const std::string path = dir.file("spin.ply");
  write_text(path, "ply\nformat binary_little_endian 1.0\nelement junk 2000000000\n" +
                       tetra_ply_binary().substr(std::string("ply\nformat binary_little_endian 1.0\n").size()));
  EXPECT_THAT(load_error(path), HasSubstr("element 'junk' has a count but no properties"));
}

// A fuzzer's find (tests/fuzz/corpus/ply/regress-version-overflows-float.ply): OpenMesh reads
// the version and the counts into float and unsigned int, and its header loop never ends once
// one overflows.
TEST(HostileFiles, APlyHeaderNumberOpenMeshCannotHoldIsRefused) {
  ScratchDir dir("plynumbers");
  const std::string rest = tetra_ply_binary().substr(std::string("ply\nformat binary_little_endian 1.0\n").size());
  write_text(dir.file("version.ply"), "ply\nformat binary_little_endian " + std::string(90, '6') + "1.0\n" + rest);
  EXPECT_THAT(load_error(dir.file("version.ply")), HasSubstr("expected 'format TYPE 1.0'"));
  write_text(dir.file("two.ply"), "ply\nformat binary_little_endian 2.0\n" + rest);
  EXPECT_THAT(load_error(dir.file("two.ply")), HasSubstr("expected 'format TYPE 1.0'"));
  write_text(dir.file("count.ply"), "ply\nformat binary_little_endian 1.0\nelement junk 4294967296\nproperty uchar a\n" + rest);
  EXPECT_THAT(load_error(dir.file("count.ply")), HasSubstr("an element count past 2^31 - 1"));
}

// Fuzzers' finds (tests/fuzz/corpus/obj, off: regress-*): OpenMesh asserted on a face whose
// line held a comment, and read "OFF\x12BINARY" as binary.
TEST(HostileFiles, ObjFaceLinesOpenMeshWouldMisreadAreRefused) {
  ScratchDir dir("objface");
  write_text(dir.file("comment.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf\t# /1\n");
  EXPECT_THAT(load_error(dir.file("comment.obj")), HasSubstr("a comment inside a face line"));
  write_text(dir.file("short.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n");
  EXPECT_THAT(load_error(dir.file("short.obj")), HasSubstr("a face needs at least 3 vertices"));
  write_text(dir.file("binary.off"), std::string("OFF\x12" "BINARY\n4 4 6\n"));
  EXPECT_THAT(load_error(dir.file("binary.off")), HasSubstr("binary OFF is not supported"));
}

// A fuzzer's find (tests/fuzz/corpus/ply/regress-faces-without-vertices.ply): OpenMesh's
// header reader segfaults on faces with no vertex element.
TEST(HostileFiles, APlyWithoutVerticesOrWithEmptyFacesIsRefused) {
  ScratchDir dir("plyfaces");
  write_text(dir.file("novertex.ply"),
             "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0\n");
  EXPECT_THAT(load_error(dir.file("novertex.ply")), HasSubstr("no vertex element"));
  write_text(dir.file("empty.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                    "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                    "end_header\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n");
  EXPECT_THAT(load_error(dir.file("empty.ply")), HasSubstr("a face of 2 vertices"));
}

// A fuzzer's find (tests/fuzz/corpus/off/regress-4off-face-of-4gib.off): a keyword holding
// "4OFF" let OpenMesh read a body the scan had not checked, and a face of 4 Gi corners.
TEST(HostileFiles, OffKeywordsWhoseLayoutIsNotCheckedAreRefused) {
  ScratchDir dir("offkeyword");
  const std::string body = "4 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n";
  for (const char* keyword : {"4OFF", "nOFF", "OFF4OFF\xff", "OFFX"}) {
    write_text(dir.file("k.off"), std::string(keyword) + "\n" + body);
    EXPECT_THAT(load_error(dir.file("k.off")), HasSubstr("is not supported")) << keyword;
  }
  // A line that holds less than OpenMesh reads from it (it reads numbers across lines; the
  // fuzzer's regress-noff-vertex-line-short.off had it read a face of 1.1 G corners).
  write_text(dir.file("short.off"), "NOFF\n4 1 0\n0 0 0\n1 0 0 0 0 1\n0 1 0 0 0 1\n0 0 1 0 0 1\n3 0 1 2\n");
  EXPECT_THAT(load_error(dir.file("short.off")), HasSubstr("vertex 0 does not have 6 numbers on its line"));
  write_text(dir.file("counts.off"), "OFF\n4 1\n0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n");
  EXPECT_THAT(load_error(dir.file("counts.off")), HasSubstr("bad vertex/face counts"));
  // Past the three counts OpenMesh reads on into the first vertex (regress-counts-line-runs-on.off).
  write_text(dir.file("more.off"), "OFF\n4 1 0 1 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n");
  EXPECT_THAT(load_error(dir.file("more.off")), HasSubstr("bad vertex/face counts"));
  // A coordinate OpenMesh's float cannot hold fails its stream, and it then read a face count
  // it had never set (regress-coordinate-past-float.off).
  write_text(dir.file("big.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 " + std::string(44, '9') + "\n3 0 1 2\n");
  EXPECT_THAT(load_error(dir.file("big.off")), HasSubstr("vertex 2's line holds '9999"));
  write_text(dir.file("bigface.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 " + std::string(44, '9') + "\n");
  EXPECT_THAT(load_error(dir.file("bigface.off")), HasSubstr("face 0's line holds '9999"));
  EXPECT_THAT(load_error(std::string(HARDLINE_SOURCE_DIR) + "/tests/fuzz/corpus/off/regress-coordinate-past-float.off"),
              HasSubstr("not a number below 2^31"));
  EXPECT_THAT(load_error(std::string(HARDLINE_SOURCE_DIR) + "/tests/fuzz/corpus/off/cube_quads_comment.off"),
              HasSubstr("comments ('#') are not supported in OFF files"));
  // A face of no corners: OpenMesh read the rest of its line as the next face's count, here
  // -10, a face of 4 G corners (regress-face-of-no-vertices.off).
  write_text(dir.file("noface.off"), "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n0 -10\n3 0 1 2\n");
  EXPECT_THAT(load_error(dir.file("noface.off")), HasSubstr("face 0 has 0 vertices; a face needs at least 3"));
  EXPECT_THAT(load_error(std::string(HARDLINE_SOURCE_DIR) + "/tests/fuzz/corpus/off/regress-face-of-no-vertices.off"),
              HasSubstr("a face needs at least 3"));
  // Numbers after a face's corners: OpenMesh reads them as the next face (a face colour lost
  // the next face; "-6 2" asked for a face of 4 G corners: regress-face-line-runs-on.off).
  for (const char* tail : {" -6 2", " 255 0 0"}) {
    write_text(dir.file("tail.off"), "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2" + std::string(tail) + "\n3 0 2 3\n");
    EXPECT_THAT(load_error(dir.file("tail.off")), HasSubstr("face 0 has numbers after its 3 vertex indices")) << tail;
  }
  EXPECT_THAT(load_error(std::string(HARDLINE_SOURCE_DIR) + "/tests/fuzz/corpus/off/regress-face-line-runs-on.off"),
              HasSubstr("numbers after its 4 vertex indices"));
  // A byte quoted from the file reaches clients as printable text.
  write_text(dir.file("bytes.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 \xff\xfe\n");
  EXPECT_THAT(load_error(dir.file("bytes.off")), HasSubstr("face 0's line holds '??'"));
  write_text(dir.file("ok.off"), "OFF\n" + body);
  EXPECT_EQ(load_scene(dir.file("ok.off")).meshes.at(0).triangles.size(), 1u);
  for (const char* name : {"tetra_colors.off", "tetra_normals.off"})  // COFF, NOFF
    EXPECT_EQ(load_scene(std::string(HARDLINE_SOURCE_DIR) + "/tests/fuzz/corpus/off/" + name).meshes.at(0).triangles.size(), 4u)
        << name;
}

// A fuzzer's find (tests/fuzz/corpus/glb/regress-image-view-past-its-buffer.glb): an image's
// bufferView reached past its 134-byte buffer, and tinygltf handed that span to stb_image,
// which read past the heap (ASan: heap-buffer-overflow). Views are checked before decoding.
TEST(HostileFiles, AnImageViewPastItsBufferIsRefusedBeforeItIsDecoded) {
  const std::string path = std::string(HARDLINE_SOURCE_DIR) + "/tests/fuzz/corpus/glb/regress-image-view-past-its-buffer.glb";
  EXPECT_THAT(load_error(path), HasSubstr("image 0's bufferView reaches past the end of its buffer"));
}

TEST(HostileFiles, BinaryOffIsRefusedBeforeOpenMeshReservesItsCounts) {
  ScratchDir dir("boff");
  std::string off = "OFF BINARY\n";
  append(off, int32_t(2000000000));
  append(off, int32_t(2000000000));
  append(off, int32_t(0));
  write_text(dir.file("big.off"), off);
  EXPECT_THAT(load_error(dir.file("big.off")), HasSubstr("binary OFF is not supported"));
}

// The tetrahedron's mesh placed on `nodes` root nodes.
std::string instanced_gltf(int nodes) {
  std::string bin;
  nlohmann::json j = tetra_gltf({}, bin);
  j["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64(bin);
  j["scenes"][0]["nodes"] = nlohmann::json::array();
  for (int i = 0; i < nodes; ++i) {
    j["nodes"].push_back({{"mesh", 0}, {"translation", {i, 0, 0}}});
    j["scenes"][0]["nodes"].push_back(j["nodes"].size() - 1);
  }
  return j.dump();
}

TEST(HostileFiles, GltfInstancesAreCountedBeforeEachCopyIsMade) {
  ScratchDir dir("inst");
  write_text(dir.file("many.gltf"), instanced_gltf(1000));  // 2 primitives of 4 triangles, 4 vertices each
  LoadOptions limits;
  limits.max_vertices = 4000;
  std::string msg = load_error(dir.file("many.gltf"), limits);
  EXPECT_THAT(msg, HasSubstr("vertices (instances counted), over the limit of 4000 (--max-vertices)"));
  limits.max_vertices = 8000;
  limits.max_triangles = 4000;
  msg = load_error(dir.file("many.gltf"), limits);
  EXPECT_THAT(msg, HasSubstr("triangles (instances counted), over the limit of 4000 (--max-triangles)"));
  limits.max_triangles = 8000;
  EXPECT_EQ(load_scene(dir.file("many.gltf"), limits).triangle_count(), 8000u);
}

// A BMP header that says 40000 x 40000 (1.6 billion texels) over a few bytes of pixels.
std::string bmp_bomb() {
  std::string out = bmp_2x2();
  const int32_t side = 40000;
  std::memcpy(out.data() + 18, &side, 4);
  std::memcpy(out.data() + 22, &side, 4);
  return out;
}

TEST(HostileFiles, AnImageIsRefusedByTheSizeItDeclaresBeforeItIsDecoded) {
  ScratchDir dir("bomb");
  std::string bin;
  nlohmann::json j = tetra_gltf({.textured = true}, bin);
  j["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64(bin);
  j["images"][0]["uri"] = "data:image/bmp;base64," + base64(bmp_bomb());
  write_text(dir.file("bomb.gltf"), j.dump());
  EXPECT_THAT(load_error(dir.file("bomb.gltf")), HasSubstr("--max-texture-pixels"));

  write_text(dir.file("tex.gltf"), tetra_gltf_text({.textured = true}));  // 2x2
  LoadOptions limits;
  limits.max_texture_pixels = 3;
  EXPECT_THAT(load_error(dir.file("tex.gltf"), limits), HasSubstr("over the limit (--max-texture-pixels)"));
  limits.max_texture_pixels = 4;
  EXPECT_EQ(load_scene(dir.file("tex.gltf"), limits).textures.size(), 1u);
}

// ---- validate_and_complete on hand-built scenes -------------------------------------------

SceneData one_triangle_scene() {
  SceneData d;
  d.source = "test:validate";
  d.materials.push_back(Material{});
  TriangleMesh m;
  m.name = "x";
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}};
  d.meshes.push_back(m);
  return d;
}

std::string validate_error(SceneData d, const LoadOptions& options = {}) {
  return scene_error([&] { validate_and_complete(d, options); });
}

TEST(Validate, ComputesAndNormalisesNormals) {
  SceneData d = one_triangle_scene();
  d.meshes[0].normals = {{0, 0, 5}, {0, 0, 0}, {NAN, 0, 0}};  // kept (normalised), zero, NaN
  validate_and_complete(d, {});
  for (const glm::vec3& n : d.meshes[0].normals) EXPECT_EQ(n, glm::vec3(0, 0, 1));
  SceneData e = one_triangle_scene();
  e.meshes[0].normals = {{1, 0, 0}};  // wrong size: all computed
  validate_and_complete(e, {});
  EXPECT_EQ(e.meshes[0].normals, std::vector<glm::vec3>(3, glm::vec3(0, 0, 1)));
}

TEST(Validate, DropsEmptyMeshesBesideOthers) {
  SceneData d = one_triangle_scene();
  TriangleMesh points;
  points.name = "points";
  points.positions = {{0, 0, 0}};
  d.meshes.insert(d.meshes.begin(), points);
  validate_and_complete(d, {});
  ASSERT_EQ(d.meshes.size(), 1u);
  EXPECT_EQ(d.meshes[0].name, "x");
}

TEST(Validate, NamesTheMeshAndTheVertexOrTriangle) {
  SceneData d = one_triangle_scene();
  d.meshes[0].positions[2].y = INFINITY;
  EXPECT_THAT(validate_error(d), HasSubstr("test:validate: mesh 'x': vertex 2 is not finite (NaN or Inf)"));
  d = one_triangle_scene();
  d.meshes[0].triangles.push_back({0, 1, 900});
  EXPECT_THAT(validate_error(d), HasSubstr("mesh 'x': triangle 1 refers to vertex 900 but the mesh has 3 vertices"));
}

TEST(Validate, RefusesBadMaterialTextureAndUvReferences) {
  SceneData d = one_triangle_scene();
  d.meshes[0].material = -1;
  EXPECT_THAT(validate_error(d), HasSubstr("mesh 'x': material -1 does not exist"));
  d.meshes[0].material = 1;
  EXPECT_THAT(validate_error(d), HasSubstr("mesh 'x': material 1 does not exist (the scene has 1 materials)"));
  d = one_triangle_scene();
  d.materials[0].base_color_texture = 0;
  EXPECT_THAT(validate_error(d), HasSubstr("texture 0 does not exist"));
  d = one_triangle_scene();
  d.materials[0].base_color.g = NAN;
  EXPECT_THAT(validate_error(d), HasSubstr("base colour must be finite and not negative"));
  d = one_triangle_scene();
  d.materials[0].kind = MaterialKind::Glass;
  d.materials[0].ior = 0.5f;
  EXPECT_THAT(validate_error(d), HasSubstr("glass needs an index of refraction >= 1"));
  d = one_triangle_scene();
  d.meshes[0].uvs = {{0, 0}};
  EXPECT_THAT(validate_error(d), HasSubstr("has 1 texture coordinates for 3 vertices"));
}

TEST(Validate, NoTrianglesAndTheLimit) {
  SceneData d = one_triangle_scene();
  d.meshes[0].triangles.clear();
  EXPECT_THAT(validate_error(d), HasSubstr("test:validate: no triangles"));
  EXPECT_THAT(validate_error(one_triangle_scene(), LoadOptions{.max_triangles = 0}),
              HasSubstr("scene has 1 triangles, over the limit of 0 (LoadOptions::max_triangles / --max-triangles)"));
}

// ---- shared real-world data (skipped when absent) -----------------------------------------

// Loads a shared file and prints how long each step took.
SceneData load_timed(const std::string& path) {
  std::string steps;
  const auto start = std::chrono::steady_clock::now();
  SceneData d = load_scene(path, {}, [&](const LoadStep& s) {
    steps += " " + s.name + " " + std::to_string(int(s.ms + 0.5)) + " ms";
  });
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cout << "[ load     ] " << path << ": " << int(ms + 0.5) << " ms (" << steps.substr(1) << ")\n";
  return d;
}

TEST(SharedData, StanfordBunny) {
  const std::string path = test::shared_data("meshes/stanford_bunny.ply");
  if (path.empty()) GTEST_SKIP() << "shared data absent: meshes/stanford_bunny.ply";
  const SceneData d = load_timed(path);
  EXPECT_EQ(d.triangle_count(), 69451u);
  EXPECT_EQ(d.vertex_count(), 35947u);
  expect_unit_normals(d.meshes.at(0));
  EXPECT_GT(d.bounds().radius(), 0.05f);
}

TEST(SharedData, DamagedHelmetHasABaseColorTexture) {
  const std::string path = test::shared_data("gltf/DamagedHelmet.glb");
  if (path.empty()) GTEST_SKIP() << "shared data absent: gltf/DamagedHelmet.glb";
  const SceneData d = load_timed(path);
  EXPECT_EQ(d.triangle_count(), 15452u);
  ASSERT_FALSE(d.textures.empty());
  EXPECT_GT(d.textures[0].width, 0);
  EXPECT_GT(d.textures[0].height, 0);
  const Material& m = d.materials.at(d.meshes.at(0).material);
  ASSERT_GE(m.base_color_texture, 0);
  EXPECT_FALSE(d.meshes[0].uvs.empty());
  for (float c : d.textures[m.base_color_texture].rgb) {  // linear, decoded from 8-bit sRGB
    ASSERT_GE(c, 0.0f);
    ASSERT_LE(c, 1.0f);
  }
}

TEST(SharedData, IridescentDishHasGlass) {
  const std::string path = test::shared_data("gltf/IridescentDishWithOlives.glb");
  if (path.empty()) GTEST_SKIP() << "shared data absent: gltf/IridescentDishWithOlives.glb";
  const SceneData d = load_timed(path);
  EXPECT_EQ(d.triangle_count(), 24448u);
  int glass = 0;
  for (const Material& m : d.materials) glass += m.kind == MaterialKind::Glass;
  EXPECT_GE(glass, 1);
}

TEST(SharedData, DracoCompressedGltfIsRefusedClearly) {
  const std::string path = test::shared_data("gltf/IridescentDishWithOlives_draco.glb");
  if (path.empty()) GTEST_SKIP() << "shared data absent: gltf/IridescentDishWithOlives_draco.glb";
  const std::string msg = load_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("Draco-compressed glTF is not supported by this build (KHR_draco_mesh_compression)"));
}

}  // namespace
}  // namespace hardline
