#pragma once
// What a ray hit: position, shading normal, material and textured base colour.
#include <cstdint>

#include <glm/geometric.hpp>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "scene/scene_data.h"

namespace hardline {

struct SurfacePoint {
  glm::vec3 position;
  glm::vec3 normal;      // shading normal, unit, facing the incoming ray
  glm::vec3 geometric;   // geometric normal, unit, facing the incoming ray
  bool front_face;       // the ray hit the side the geometric normal points to (entering glass)
  glm::vec3 base_color;  // linear, texture applied
  const Material* material;
};

// Bilinear, repeat-wrapped lookup; uv (0,0) is the top-left texel corner as in glTF.
glm::vec3 sample_texture(const Texture& texture, glm::vec2 uv);

// geom_id indexes the scene's meshes; (u, v) are Embree's barycentrics; ng is Embree's Ng.
// Inline: it runs once per hit on the hottest path.
inline SurfacePoint surface_at(const SceneData& data, unsigned geom_id, unsigned prim_id, float u, float v,
                        const glm::vec3& origin, const glm::vec3& dir, float t, const glm::vec3& ng) {
  const TriangleMesh& mesh = data.meshes[geom_id];
  const float w = 1.0f - u - v;
  SurfacePoint sp;
  sp.position = origin + dir * t;
  sp.geometric = glm::normalize(ng);
  sp.front_face = glm::dot(sp.geometric, dir) < 0.0f;
  if (!sp.front_face) sp.geometric = -sp.geometric;
  const glm::uvec3 tri = mesh.triangles[prim_id];
  glm::vec3 n = mesh.normals[tri.x] * w + mesh.normals[tri.y] * u + mesh.normals[tri.z] * v;
  const float len = glm::length(n);
  n = len > 0.0f ? n / len : sp.geometric;
  // Shading normals follow the geometric side, so back faces shade like front faces.
  if (glm::dot(n, sp.geometric) < 0.0f) n = -n;
  sp.normal = n;
  sp.material = &data.materials[size_t(mesh.material)];
  sp.base_color = sp.material->base_color;
  if (sp.material->base_color_texture >= 0 && !mesh.uvs.empty()) {
    const glm::vec2 uv = mesh.uvs[tri.x] * w + mesh.uvs[tri.y] * u + mesh.uvs[tri.z] * v;
    sp.base_color *= sample_texture(data.textures[size_t(sp.material->base_color_texture)], uv);
  }
  return sp;
}

}  // namespace hardline
