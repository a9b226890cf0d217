#include "features/feature_mesh.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <unordered_map>

#include <glm/geometric.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "features/feature_lines.h"

namespace hardline {

namespace {

struct PositionKey {
  uint32_t x, y, z;
  bool operator==(const PositionKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct PositionHash {
  size_t operator()(const PositionKey& k) const {
    uint64_t h = k.x * 0x9E3779B97F4A7C15ull;
    h ^= (k.y + 0x632BE59BD9B4E019ull + (h << 6) + (h >> 2));
    h ^= (k.z + 0x85EBCA77C2B2AE63ull + (h << 6) + (h >> 2));
    return size_t(h);
  }
};
PositionKey key_of(const glm::vec3& p) {
  // +0.0 and -0.0 are the same point.
  const float c[3] = {p.x == 0.0f ? 0.0f : p.x, p.y == 0.0f ? 0.0f : p.y, p.z == 0.0f ? 0.0f : p.z};
  PositionKey k;
  std::memcpy(&k.x, &c[0], 4);
  std::memcpy(&k.y, &c[1], 4);
  std::memcpy(&k.z, &c[2], 4);
  return k;
}

// Voronoi area of each corner of a triangle restricted to it (trimesh2 TriMesh_pointareas.cc:
// circumcentre split, or the obtuse-triangle rule of Meyer et al. 2003).
glm::vec3 corner_areas_of(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& p2) {
  const glm::vec3 e[3] = {p2 - p1, p0 - p2, p1 - p0};
  const float area = 0.5f * glm::length(glm::cross(e[0], e[1]));
  if (!(area > 0.0f)) return glm::vec3(0.0f);
  const float l2[3] = {glm::dot(e[0], e[0]), glm::dot(e[1], e[1]), glm::dot(e[2], e[2])};
  const float bcw[3] = {l2[0] * (l2[1] + l2[2] - l2[0]), l2[1] * (l2[2] + l2[0] - l2[1]),
                        l2[2] * (l2[0] + l2[1] - l2[2])};
  glm::vec3 c;
  if (bcw[0] <= 0.0f) {
    c[1] = -0.25f * l2[2] * area / glm::dot(e[0], e[2]);
    c[2] = -0.25f * l2[1] * area / glm::dot(e[0], e[1]);
    c[0] = area - c[1] - c[2];
  } else if (bcw[1] <= 0.0f) {
    c[2] = -0.25f * l2[0] * area / glm::dot(e[1], e[0]);
    c[0] = -0.25f * l2[2] * area / glm::dot(e[1], e[2]);
    c[1] = area - c[2] - c[0];
  } else if (bcw[2] <= 0.0f) {
    c[0] = -0.25f * l2[1] * area / glm::dot(e[2], e[1]);
    c[1] = -0.25f * l2[0] * area / glm::dot(e[2], e[0]);
    c[2] = area - c[0] - c[1];
  } else {
    const float scale = 0.5f * area / (bcw[0] + bcw[1] + bcw[2]);
    for (int j = 0; j < 3; ++j) c[j] = scale * (bcw[(j + 1) % 3] + bcw[(j + 2) % 3]);
  }
  return c;
}

}  // namespace

std::vector<uint32_t> weld_positions(std::vector<glm::vec3>& positions, std::vector<glm::uvec3>& faces) {
  std::unordered_map<PositionKey, uint32_t, PositionHash> index;
  index.reserve(positions.size());
  std::vector<uint32_t> remap(positions.size());
  std::vector<glm::vec3> welded;
  welded.reserve(positions.size());
  for (size_t i = 0; i < positions.size(); ++i) {
    auto [it, inserted] = index.try_emplace(key_of(positions[i]), uint32_t(welded.size()));
    if (inserted) welded.push_back(positions[i]);
    remap[i] = it->second;
  }
  for (glm::uvec3& f : faces) f = {remap[f.x], remap[f.y], remap[f.z]};
  positions = std::move(welded);
  return remap;
}

FeatureMesh make_feature_mesh(std::vector<glm::vec3> positions, std::vector<glm::uvec3> faces) {
  if (positions.empty() || faces.empty())
    throw FeatureError("feature lines need a mesh with at least one triangle (got " +
                       std::to_string(positions.size()) + " vertices, " + std::to_string(faces.size()) + " faces)");
  FeatureMesh m;
  const size_t nv = positions.size();
  m.faces.reserve(faces.size());
  for (const glm::uvec3& f : faces) {
    if (f.x >= nv || f.y >= nv || f.z >= nv)
      throw FeatureError("feature mesh: face index out of range (" + std::to_string(std::max({f.x, f.y, f.z})) +
                         " >= " + std::to_string(nv) + " vertices)");
    if (f.x == f.y || f.y == f.z || f.z == f.x) continue;  // degenerate: no area, no curvature
    m.faces.push_back(f);
  }
  if (m.faces.empty()) throw FeatureError("feature mesh: every face is degenerate (repeated vertex index)");
  m.positions = std::move(positions);
  const size_t nf = m.faces.size();

  // Vertex -> face adjacency in face order, so every per-vertex sum below is deterministic.
  m.vf_begin.assign(nv + 1, 0);
  for (const glm::uvec3& f : m.faces)
    for (int j = 0; j < 3; ++j) ++m.vf_begin[f[j] + 1];
  for (size_t v = 0; v < nv; ++v) m.vf_begin[v + 1] += m.vf_begin[v];
  m.vf_face.resize(nf * 3);
  m.vf_corner.resize(nf * 3);
  {
    std::vector<uint32_t> fill(m.vf_begin.begin(), m.vf_begin.end() - 1);
    for (size_t i = 0; i < nf; ++i)
      for (int j = 0; j < 3; ++j) {
        const uint32_t slot = fill[m.faces[i][j]]++;
        m.vf_face[slot] = uint32_t(i);
        m.vf_corner[slot] = uint8_t(j);
      }
  }

  m.corner_areas.resize(nf);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nf, 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const glm::uvec3 f = m.faces[i];
      m.corner_areas[i] = corner_areas_of(m.positions[f.x], m.positions[f.y], m.positions[f.z]);
    }
  });

  m.normals.resize(nv);
  m.point_areas.resize(nv);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v < r.end(); ++v) {
      glm::vec3 n(0.0f);
      float area = 0.0f;
      for (uint32_t k = m.vf_begin[v]; k < m.vf_begin[v + 1]; ++k) {
        const uint32_t fi = m.vf_face[k];
        const int j = m.vf_corner[k];
        const glm::uvec3 f = m.faces[fi];
        const glm::vec3& p0 = m.positions[f.x];
        const glm::vec3& p1 = m.positions[f.y];
        const glm::vec3& p2 = m.positions[f.z];
        // Max 1999 weights, as trimesh2's default normals: the face normal over the squared
        // lengths of the corner's two edges (exact for a sphere).
        const glm::vec3 a = p0 - p1, b = p1 - p2, c = p2 - p0;
        const float l2a = glm::dot(a, a), l2b = glm::dot(b, b), l2c = glm::dot(c, c);
        if (l2a > 0.0f && l2b > 0.0f && l2c > 0.0f) {
          const glm::vec3 fn = glm::cross(a, b);
          const float w = j == 0 ? 1.0f / (l2a * l2c) : j == 1 ? 1.0f / (l2b * l2a) : 1.0f / (l2c * l2b);
          n += fn * w;
        }
        area += m.corner_areas[fi][j];
      }
      const float len = glm::length(n);
      m.normals[v] = len > 0.0f && std::isfinite(len) ? n / len : glm::vec3(0.0f, 0.0f, 1.0f);
      m.point_areas[v] = area;
    }
  });

  glm::vec3 lo(1e30f), hi(-1e30f);
  for (const glm::vec3& p : m.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  m.center = 0.5f * (lo + hi);
  float r2 = 0.0f;
  for (const glm::vec3& p : m.positions) {
    const glm::vec3 d = p - m.center;
    r2 = std::max(r2, glm::dot(d, d));
  }
  m.radius = std::sqrt(r2);
  return m;
}

FeatureMesh feature_mesh_from_scene(const SceneData& scene) {
  std::vector<glm::vec3> positions;
  std::vector<glm::uvec3> faces;
  positions.reserve(scene.vertex_count());
  faces.reserve(scene.triangle_count());
  for (const TriangleMesh& mesh : scene.meshes) {
    const uint32_t base = uint32_t(positions.size());
    positions.insert(positions.end(), mesh.positions.begin(), mesh.positions.end());
    for (const glm::uvec3& t : mesh.triangles) faces.push_back(t + glm::uvec3(base));
  }
  if (faces.empty())
    throw FeatureError(scene.source + ": the scene has no triangles to draw feature lines on");
  weld_positions(positions, faces);
  return make_feature_mesh(std::move(positions), std::move(faces));
}

}  // namespace hardline
