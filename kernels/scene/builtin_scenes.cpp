// Procedural scenes that need no files: a known, deterministic workload for demos and tests.
// "default": a (2,3) torus-knot tube with a gentle bump pattern, a glass sphere and a
// checkered ground plane; Y is up, the knot spans about [-1.1, 1.1] in x and y.
#include <cmath>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "scene/load_scene.h"

namespace hardline {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The (p,q) torus knot on a torus of radii 2 and 1, scaled by 1/3 so it spans radius ~1.
struct TorusKnot {
  double p = 2.0, q = 3.0, scale = 1.0 / 3.0;

  glm::dvec3 at(double t) const {
    const double r = 2.0 + std::cos(q * t);
    return scale * glm::dvec3(r * std::cos(p * t), r * std::sin(p * t), -std::sin(q * t));
  }
  glm::dvec3 d1(double t) const {
    const double r = 2.0 + std::cos(q * t), sq = std::sin(q * t), cp = std::cos(p * t), sp = std::sin(p * t);
    return scale * glm::dvec3(-q * sq * cp - p * r * sp, -q * sq * sp + p * r * cp, -q * std::cos(q * t));
  }
  glm::dvec3 d2(double t) const {
    const double r = 2.0 + std::cos(q * t), sq = std::sin(q * t), cq = std::cos(q * t);
    const double cp = std::cos(p * t), sp = std::sin(p * t);
    return scale * glm::dvec3(-q * q * cq * cp + 2 * p * q * sq * sp - p * p * r * cp,
                              -q * q * cq * sp - 2 * p * q * sq * cp - p * p * r * sp, q * q * sq);
  }
};

// The tube's surface as a closed form of (u along the knot, v around the tube), on the
// Frenet frame (well defined: this knot's curvature never vanishes).
struct KnotTube {
  TorusKnot knot;
  double radius = 0.12;
  double bump = 0.012;  // 10% of the radius: visible in shading, not in the silhouette

  glm::dvec3 radial(double u, double v) const {
    const glm::dvec3 t = glm::normalize(knot.d1(u));
    const glm::dvec3 b = glm::normalize(glm::cross(knot.d1(u), knot.d2(u)));
    const glm::dvec3 n = glm::cross(b, t);
    return std::cos(v) * n + std::sin(v) * b;
  }
  glm::dvec3 at(double u, double v) const {
    const double r = radius + bump * std::sin(48.0 * u) * std::sin(4.0 * v);
    return knot.at(u) + r * radial(u, v);
  }
  // Normal from the surface's own partial derivatives (central differences of the closed
  // form, not of the mesh), so shading is smooth whatever the tessellation.
  glm::dvec3 normal(double u, double v) const {
    const double h = 1e-5;
    const glm::dvec3 du = at(u + h, v) - at(u - h, v);
    const glm::dvec3 dv = at(u, v + h) - at(u, v - h);
    const glm::dvec3 n = glm::normalize(glm::cross(du, dv));
    return glm::dot(n, radial(u, v)) < 0.0 ? -n : n;
  }
};

TriangleMesh knot_mesh(int along, int around) {
  const KnotTube tube;
  TriangleMesh m;
  m.name = "torus knot";
  m.positions.reserve(static_cast<size_t>(along) * around);
  m.normals.reserve(m.positions.capacity());
  for (int i = 0; i < along; ++i)
    for (int j = 0; j < around; ++j) {
      const double u = 2.0 * kPi * i / along, v = 2.0 * kPi * j / around;
      m.positions.emplace_back(tube.at(u, v));
      m.normals.emplace_back(tube.normal(u, v));
    }
  const auto id = [&](int i, int j) { return static_cast<unsigned>((i % along) * around + (j % around)); };
  for (int i = 0; i < along; ++i)
    for (int j = 0; j < around; ++j) {
      const unsigned a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      // Orient each triangle along the outward normal (the Frenet frame's handedness decides).
      const glm::vec3 face = glm::cross(m.positions[b] - m.positions[a], m.positions[c] - m.positions[a]);
      if (glm::dot(face, m.normals[a]) >= 0.0f) {
        m.triangles.emplace_back(a, b, c);
        m.triangles.emplace_back(a, c, d);
      } else {
        m.triangles.emplace_back(a, c, b);
        m.triangles.emplace_back(a, d, c);
      }
    }
  return m;
}

TriangleMesh sphere_mesh(const glm::vec3& center, float radius, int stacks, int slices) {
  TriangleMesh m;
  m.name = "glass sphere";
  for (int i = 0; i <= stacks; ++i)
    for (int j = 0; j <= slices; ++j) {
      const double theta = kPi * i / stacks, phi = 2.0 * kPi * j / slices;
      const glm::vec3 n(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
      m.positions.push_back(center + radius * n);
      m.normals.push_back(n);
    }
  const auto id = [&](int i, int j) { return static_cast<unsigned>(i * (slices + 1) + j); };
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      const unsigned a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      if (i != stacks - 1) m.triangles.emplace_back(a, c, b);  // the last row's b and c are the pole
      if (i != 0) m.triangles.emplace_back(a, d, c);           // the first row's a and d are the pole
    }
  return m;
}

TriangleMesh ground_mesh(float y, float half) {
  TriangleMesh m;
  m.name = "ground";
  m.positions = {{-half, y, -half}, {-half, y, half}, {half, y, half}, {half, y, -half}};
  m.normals.assign(4, glm::vec3(0.0f, 1.0f, 0.0f));
  m.uvs = {{0.0f, 0.0f}, {0.0f, 1.0f}, {1.0f, 1.0f}, {1.0f, 0.0f}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

Texture checker(int size, int checks, float light, float dark) {
  Texture t;
  t.name = "checker";
  t.width = t.height = size;
  t.rgb.resize(static_cast<size_t>(size) * size * 3);
  const int cell = size / checks;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const float v = ((x / cell + y / cell) % 2 == 0) ? light : dark;
      float* px = &t.rgb[(static_cast<size_t>(y) * size + x) * 3];
      px[0] = px[1] = px[2] = v;
    }
  return t;
}

SceneData default_scene() {
  SceneData data;
  data.source = "builtin:default";

  Material knot;
  knot.name = "orange";
  knot.base_color = {0.8f, 0.35f, 0.1f};
  knot.specular = 0.4f;
  knot.shininess = 64.0f;
  Material ground;
  ground.name = "ground";
  ground.base_color = glm::vec3(0.7f);
  ground.base_color_texture = 0;
  ground.specular = 0.05f;
  Material glass;
  glass.name = "glass";
  glass.kind = MaterialKind::Glass;
  glass.base_color = glm::vec3(1.0f);
  glass.specular = 0.5f;
  glass.shininess = 256.0f;
  glass.ior = 1.5f;
  data.materials = {knot, ground, glass};
  data.textures.push_back(checker(480, 16, 1.0f, 0.55f));  // 4 m ground: 0.25 m checks

  TriangleMesh k = knot_mesh(768, 48);  // 73,728 triangles
  k.material = 0;
  float lowest = 1e30f;
  for (const glm::vec3& p : k.positions) lowest = std::fmin(lowest, p.y);

  // Large enough for the knot's shadow, small enough that framing the bounds frames the knot.
  TriangleMesh plane = ground_mesh(lowest, 2.0f);
  plane.material = 1;
  const float r = 0.5f;
  TriangleMesh sphere = sphere_mesh({1.35f, lowest + r, 0.75f}, r, 64, 64);  // 8,064 triangles
  sphere.material = 2;

  data.meshes.push_back(std::move(k));
  data.meshes.push_back(std::move(plane));
  data.meshes.push_back(std::move(sphere));
  return data;
}

}  // namespace

std::vector<std::string> builtin_scene_names() { return {"default"}; }

SceneData builtin_scene(const std::string& name) {
  if (name == "default") return default_scene();
  throw SceneError("builtin:" + name, "unknown builtin scene; available: default");
}

}  // namespace hardline
