#include "trace_scenes.h"

#include <cmath>

namespace hardline::test {

TriangleMesh uv_sphere(const glm::vec3& center, float radius, int segments, int material) {
  TriangleMesh m;
  m.name = "sphere";
  m.material = material;
  const int rings = segments / 2;
  for (int j = 0; j <= rings; ++j) {
    const float theta = float(M_PI) * float(j) / float(rings);
    for (int i = 0; i <= segments; ++i) {
      const float phi = 2.0f * float(M_PI) * float(i) / float(segments);
      const glm::vec3 n{std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi)};
      m.positions.push_back(center + radius * n);
      m.normals.push_back(n);
    }
  }
  const int row = segments + 1;
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < segments; ++i) {
      const unsigned a = unsigned(j * row + i), b = a + 1, c = a + unsigned(row), d = c + 1;
      if (j != 0) m.triangles.push_back({a, b, c});
      if (j != rings - 1) m.triangles.push_back({b, d, c});
    }
  return m;
}

TriangleMesh quad_z(float z0, float half, int material) {
  TriangleMesh m;
  m.name = "quad";
  m.material = material;
  m.positions = {{-half, -half, z0}, {half, -half, z0}, {half, half, z0}, {-half, half, z0}};
  m.normals.assign(4, {0.0f, 0.0f, 1.0f});
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

SceneData single_sphere_scene(float radius, int segments) {
  SceneData data;
  data.source = "test:sphere";
  data.materials.push_back(Material{});
  data.meshes.push_back(uv_sphere({0.0f, 0.0f, 0.0f}, radius, segments, 0));
  return data;
}

}  // namespace hardline::test
