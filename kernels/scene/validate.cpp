// validate_and_complete: the one place that decides whether a loaded scene is renderable,
// so every loader (and the builtins) produce the same guarantees for Scene::build.
#include <cmath>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vector_relational.hpp>

#include "scene/load_scene.h"

namespace hardline {
namespace {

bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
bool finite(const glm::vec2& v) { return std::isfinite(v.x) && std::isfinite(v.y); }

std::string mesh_label(const TriangleMesh& m, size_t index) {
  return "mesh '" + (m.name.empty() ? std::to_string(index) : m.name) + "'";
}

// Area-weighted vertex normals: the unnormalised face normal's length is twice the area.
std::vector<glm::vec3> area_weighted_normals(const TriangleMesh& m) {
  std::vector<glm::vec3> n(m.positions.size(), glm::vec3(0.0f));
  for (const glm::uvec3& t : m.triangles) {
    const glm::vec3 face = glm::cross(m.positions[t.y] - m.positions[t.x], m.positions[t.z] - m.positions[t.x]);
    n[t.x] += face;
    n[t.y] += face;
    n[t.z] += face;
  }
  return n;
}

// A unit normal, or +Z where none is defined (unreferenced vertex, only degenerate faces).
glm::vec3 unit_or_up(const glm::vec3& v) {
  const float len = glm::length(v);
  return (std::isfinite(len) && len > 1e-30f) ? v / len : glm::vec3(0.0f, 0.0f, 1.0f);
}

void check_geometry(const SceneData& data, const TriangleMesh& m, size_t index) {
  const size_t nv = m.positions.size();
  for (size_t i = 0; i < nv; ++i)
    if (!finite(m.positions[i]))
      throw SceneError(data.source, mesh_label(m, index) + ": vertex " + std::to_string(i) +
                                        " is not finite (NaN or Inf)");
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const glm::uvec3& tri = m.triangles[t];
    for (int k = 0; k < 3; ++k)
      if (tri[k] >= nv)
        throw SceneError(data.source, mesh_label(m, index) + ": triangle " + std::to_string(t) +
                                          " refers to vertex " + std::to_string(tri[k]) +
                                          " but the mesh has " + std::to_string(nv) + " vertices");
  }
  if (!m.uvs.empty()) {
    if (m.uvs.size() != nv)
      throw SceneError(data.source, mesh_label(m, index) + ": has " + std::to_string(m.uvs.size()) +
                                        " texture coordinates for " + std::to_string(nv) + " vertices");
    for (size_t i = 0; i < nv; ++i)
      if (!finite(m.uvs[i]))
        throw SceneError(data.source, mesh_label(m, index) + ": texture coordinate " + std::to_string(i) +
                                          " is not finite (NaN or Inf)");
  }
  if (m.material < 0 || static_cast<size_t>(m.material) >= data.materials.size())
    throw SceneError(data.source, mesh_label(m, index) + ": material " + std::to_string(m.material) +
                                      " does not exist (the scene has " +
                                      std::to_string(data.materials.size()) + " materials)");
}

// Keeps the given normals where usable (normalised), computes the rest.
void complete_normals(TriangleMesh& m) {
  if (m.normals.size() != m.positions.size()) {
    m.normals = area_weighted_normals(m);
    for (glm::vec3& n : m.normals) n = unit_or_up(n);
    return;
  }
  std::vector<glm::vec3> computed;  // only built if some given normal is unusable
  for (size_t i = 0; i < m.normals.size(); ++i) {
    const glm::vec3 n = m.normals[i];
    const float len = glm::length(n);
    if (finite(n) && std::isfinite(len) && len > 1e-12f) {
      m.normals[i] = n / len;
      continue;
    }
    if (computed.empty()) computed = area_weighted_normals(m);
    m.normals[i] = unit_or_up(computed[i]);
  }
}

void check_materials(const SceneData& data) {
  for (size_t i = 0; i < data.materials.size(); ++i) {
    const Material& mat = data.materials[i];
    const std::string label = "material '" + mat.name + "' (" + std::to_string(i) + "): ";
    // The shaders divide by and exponentiate these: a NaN would spread through a whole frame.
    if (!finite(mat.base_color) || glm::any(glm::lessThan(mat.base_color, glm::vec3(0.0f))))
      throw SceneError(data.source, label + "base colour must be finite and not negative");
    if (!std::isfinite(mat.specular) || mat.specular < 0.0f || !std::isfinite(mat.shininess) || mat.shininess < 0.0f)
      throw SceneError(data.source, label + "specular and shininess must be finite and not negative");
    if (mat.kind == MaterialKind::Glass && !(std::isfinite(mat.ior) && mat.ior >= 1.0f))
      throw SceneError(data.source, label + "glass needs an index of refraction >= 1, not " + std::to_string(mat.ior));
    const int tex = mat.base_color_texture;
    if (tex < -1 || (tex >= 0 && static_cast<size_t>(tex) >= data.textures.size()))
      throw SceneError(data.source, label + "texture " + std::to_string(tex) + " does not exist (the scene has " +
                                        std::to_string(data.textures.size()) + " textures)");
  }
  for (size_t i = 0; i < data.textures.size(); ++i) {
    const Texture& t = data.textures[i];
    if (t.width <= 0 || t.height <= 0 ||
        t.rgb.size() != static_cast<size_t>(t.width) * static_cast<size_t>(t.height) * 3)
      throw SceneError(data.source, "texture '" + t.name + "' (" + std::to_string(i) + "): " +
                                        std::to_string(t.width) + "x" + std::to_string(t.height) + " with " +
                                        std::to_string(t.rgb.size()) + " floats, expected 3 per texel");
  }
}

}  // namespace

void validate_and_complete(SceneData& data, const LoadOptions& options) {
  const size_t triangles = data.triangle_count();
  if (triangles == 0 && !data.volume) throw SceneError(data.source, "no triangles (nothing to render in this file)");
  if (triangles > options.max_triangles)
    throw SceneError(data.source, "scene has " + std::to_string(triangles) + " triangles, over the limit of " +
                                      std::to_string(options.max_triangles) +
                                      " (LoadOptions::max_triangles / --max-triangles)");
  size_t vertices = 0;
  for (const TriangleMesh& m : data.meshes) vertices += m.positions.size();
  if (vertices > options.max_vertices)
    throw SceneError(data.source, "scene has " + std::to_string(vertices) + " vertices, over the limit of " +
                                      std::to_string(options.max_vertices) + " (--max-vertices)");

  // A lone points or lines primitive has nothing to trace; the scene keeps its other meshes.
  std::erase_if(data.meshes, [](const TriangleMesh& m) { return m.triangles.empty(); });

  check_materials(data);
  for (size_t i = 0; i < data.meshes.size(); ++i) {
    check_geometry(data, data.meshes[i], i);
    complete_normals(data.meshes[i]);
  }
}

}  // namespace hardline
