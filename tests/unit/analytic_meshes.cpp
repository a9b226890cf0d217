#include "analytic_meshes.h"

#include <cmath>
#include <map>

#include <glm/geometric.hpp>

namespace hardline {

namespace {
constexpr float kTwoPi = 6.28318530717958647692f;
}

FeatureMesh icosphere(const glm::vec3& center, float radius, int levels) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<glm::vec3> p = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                              {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (glm::vec3& v : p) v = glm::normalize(v);
  std::vector<glm::uvec3> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                               {11, 10, 2}, {10, 7, 6}, {7, 1, 8},   {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                               {3, 8, 9},   {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<unsigned, unsigned>, unsigned> mid;
    auto midpoint = [&](unsigned a, unsigned b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      p.push_back(glm::normalize(p[a] + p[b]));
      return mid[key] = unsigned(p.size() - 1);
    };
    std::vector<glm::uvec3> g;
    g.reserve(f.size() * 4);
    for (const glm::uvec3& tri : f) {
      const unsigned a = midpoint(tri.x, tri.y), b = midpoint(tri.y, tri.z), c = midpoint(tri.z, tri.x);
      g.push_back({tri.x, a, c});
      g.push_back({tri.y, b, a});
      g.push_back({tri.z, c, b});
      g.push_back({a, b, c});
    }
    f.swap(g);
  }
  for (glm::vec3& v : p) v = center + radius * v;
  return make_feature_mesh(std::move(p), std::move(f));
}

FeatureMesh cylinder(float radius, float half_height, int segments, int rings) {
  std::vector<glm::vec3> p;
  std::vector<glm::uvec3> f;
  for (int j = 0; j <= rings; ++j)
    for (int i = 0; i < segments; ++i) {
      const float a = kTwoPi * float(i) / float(segments);
      // Alternate rings are rotated half a step: near-equilateral triangles.
      const float a2 = a + (j % 2 ? 0.5f * kTwoPi / float(segments) : 0.0f);
      p.push_back({radius * std::sin(a2), -half_height + 2.0f * half_height * float(j) / float(rings),
                   radius * std::cos(a2)});
    }
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < segments; ++i) {
      const unsigned i1 = unsigned((i + 1) % segments);
      const unsigned a = unsigned(j * segments + i), b = unsigned(j * segments) + i1;
      const unsigned c = unsigned((j + 1) * segments + i), d = unsigned((j + 1) * segments) + i1;
      if (j % 2 == 0) {
        f.push_back({a, b, c});
        f.push_back({b, d, c});
      } else {
        f.push_back({a, d, c});
        f.push_back({a, b, d});
      }
    }
  return make_feature_mesh(std::move(p), std::move(f));
}

FeatureMesh revolve_closed_profile(const std::function<glm::vec2(float)>& profile, int n_profile, int n_around) {
  std::vector<glm::vec3> p;
  std::vector<glm::uvec3> f;
  for (int j = 0; j < n_around; ++j) {
    const float phi = kTwoPi * float(j) / float(n_around);
    for (int i = 0; i < n_profile; ++i) {
      const float t = kTwoPi * (float(i) + (j % 2 ? 0.5f : 0.0f)) / float(n_profile);
      const glm::vec2 q = profile(t);
      p.push_back({q.x * std::cos(phi), q.y, q.x * std::sin(phi)});
    }
  }
  for (int j = 0; j < n_around; ++j) {
    const unsigned j1 = unsigned((j + 1) % n_around);
    for (int i = 0; i < n_profile; ++i) {
      const unsigned i1 = unsigned((i + 1) % n_profile);
      const unsigned a = unsigned(j * n_profile + i), b = unsigned(j * n_profile) + i1;
      const unsigned c = j1 * unsigned(n_profile) + unsigned(i), d = j1 * unsigned(n_profile) + i1;
      // Outward for a counter-clockwise profile revolved from +x towards +z.
      if (j % 2 == 0) {
        f.push_back({a, b, c});
        f.push_back({b, d, c});
      } else {
        f.push_back({a, b, d});
        f.push_back({a, d, c});
      }
    }
  }
  return make_feature_mesh(std::move(p), std::move(f));
}

FeatureMesh torus(float R, float a, int tube_segments, int around_segments) {
  return revolve_closed_profile([=](float t) { return glm::vec2(R + a * std::cos(t), a * std::sin(t)); },
                                tube_segments, around_segments);
}

FeatureMesh height_field(const std::function<float(float, float)>& fn, glm::vec2 lo, glm::vec2 hi, int nx, int ny) {
  std::vector<glm::vec3> p;
  std::vector<glm::uvec3> f;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const float x = lo.x + (hi.x - lo.x) * float(i) / float(nx);
      const float y = lo.y + (hi.y - lo.y) * float(j) / float(ny);
      p.push_back({x, y, fn(x, y)});
    }
  const unsigned row = unsigned(nx + 1);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const unsigned a = unsigned(j) * row + unsigned(i), b = a + 1, c = a + row, d = c + 1;
      if ((i + j) % 2 == 0) {  // alternate diagonals: no preferred direction
        f.push_back({a, b, d});
        f.push_back({a, d, c});
      } else {
        f.push_back({a, b, c});
        f.push_back({b, d, c});
      }
    }
  return make_feature_mesh(std::move(p), std::move(f));
}

SceneData scene_from_feature_mesh(const FeatureMesh& mesh, const std::string& name) {
  SceneData s;
  s.source = "builtin:" + name;
  TriangleMesh t;
  t.name = name;
  t.positions = mesh.positions;
  t.normals = mesh.normals;
  t.triangles = mesh.faces;
  s.meshes.push_back(std::move(t));
  s.materials.push_back(Material{});
  return s;
}

}  // namespace hardline
