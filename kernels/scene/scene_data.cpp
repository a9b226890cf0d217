#include "scene/scene_data.h"

#include "scene/volume.h"

#include <glm/common.hpp>
#include <glm/geometric.hpp>

namespace hardline {

void Bounds::extend(const glm::vec3& p) {
  lo = glm::min(lo, p);
  hi = glm::max(hi, p);
}

float Bounds::radius() const { return empty() ? 0.0f : 0.5f * glm::length(hi - lo); }

size_t SceneData::triangle_count() const {
  size_t n = 0;
  for (const TriangleMesh& m : meshes) n += m.triangles.size();
  return n;
}

size_t SceneData::vertex_count() const {
  size_t n = 0;
  for (const TriangleMesh& m : meshes) n += m.positions.size();
  return n;
}

Bounds SceneData::bounds() const {
  Bounds b;
  for (const TriangleMesh& m : meshes)
    for (const glm::vec3& p : m.positions) b.extend(p);
  if (volume) {
    const Bounds vb = volume->world_bounds();
    if (!vb.empty()) {
      b.extend(vb.lo);
      b.extend(vb.hi);
    }
  }
  return b;
}

}  // namespace hardline
