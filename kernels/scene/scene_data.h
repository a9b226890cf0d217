#pragma once
// The plain, renderer-agnostic description of a scene: world-space triangle meshes,
// materials and textures. Loaders produce it; Scene (scene.h) makes it resident with a BVH.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace hardline {

// Linear RGB texels, row-major, top row first (glTF UV (0,0) is the top-left texel).
struct Texture {
  std::string name;
  int width = 0;
  int height = 0;
  std::vector<float> rgb;  // 3 floats per texel, already decoded from sRGB to linear
};

enum class MaterialKind { Opaque, Glass };

struct Material {
  std::string name;
  MaterialKind kind = MaterialKind::Opaque;
  glm::vec3 base_color{0.8f, 0.8f, 0.8f};  // linear; multiplied by the texture when present
  int base_color_texture = -1;             // index into SceneData::textures, -1 for none
  float specular = 0.0f;                   // Phong weight (SciVis "Ks")
  float shininess = 32.0f;                 // Phong exponent (SciVis "Ns")
  float ior = 1.5f;                        // glass only
};

// One triangle mesh, already transformed to world space by the loader.
struct TriangleMesh {
  std::string name;
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;    // per vertex, unit length; same size as positions
  std::vector<glm::vec2> uvs;        // per vertex, or empty
  std::vector<glm::uvec3> triangles; // indices into positions
  int material = 0;                  // index into SceneData::materials
};

struct Bounds {
  glm::vec3 lo{1e30f, 1e30f, 1e30f};
  glm::vec3 hi{-1e30f, -1e30f, -1e30f};

  bool empty() const { return lo.x > hi.x; }
  void extend(const glm::vec3& p);
  glm::vec3 center() const { return (lo + hi) * 0.5f; }
  float radius() const;  // half the diagonal
};

struct VolumeData;  // scene/volume.h

struct SceneData {
  std::string source;  // path or builtin:NAME, for messages
  std::vector<TriangleMesh> meshes;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  // A scalar volume (.vdb scenes), ray-marched by the tracer inside its box; may come with
  // or without meshes. Shared: resident once, never copied per session.
  std::shared_ptr<const VolumeData> volume;

  size_t triangle_count() const;
  size_t vertex_count() const;
  Bounds bounds() const;  // meshes and the volume's box
};

}  // namespace hardline
