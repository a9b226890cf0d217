#include "features/mesh_prep.h"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include <algorithm>
#include <cstdint>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "features/feature_lines.h"

namespace hardline {

namespace {

using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;

// Undirected edges with how many faces use them, sorted: the neighbour lists and the
// boundary (edges with one face) both come from it.
struct EdgeUse {
  uint32_t a, b, faces;
};

std::vector<EdgeUse> edge_uses(const std::vector<glm::uvec3>& faces) {
  std::vector<uint64_t> keys;
  keys.reserve(faces.size() * 3);
  for (const glm::uvec3& f : faces)
    for (int j = 0; j < 3; ++j) {
      const uint32_t a = f[j], b = f[(j + 1) % 3];
      keys.push_back((uint64_t(std::min(a, b)) << 32) | std::max(a, b));
    }
  std::sort(keys.begin(), keys.end());
  std::vector<EdgeUse> edges;
  for (size_t i = 0; i < keys.size();) {
    size_t j = i;
    while (j < keys.size() && keys[j] == keys[i]) ++j;
    edges.push_back({uint32_t(keys[i] >> 32), uint32_t(keys[i] & 0xffffffffu), uint32_t(j - i)});
    i = j;
  }
  return edges;
}

}  // namespace

void taubin_smooth(std::vector<glm::vec3>& positions, const std::vector<glm::uvec3>& faces,
                   const TaubinOptions& options) {
  const size_t nv = positions.size();
  if (nv == 0 || faces.empty() || options.iterations <= 0) return;
  const std::vector<EdgeUse> edges = edge_uses(faces);
  std::vector<uint32_t> begin(nv + 1, 0);
  std::vector<uint8_t> boundary(nv, 0);
  for (const EdgeUse& e : edges) {
    ++begin[e.a + 1];
    ++begin[e.b + 1];
    if (e.faces == 1) boundary[e.a] = boundary[e.b] = 1;
  }
  for (size_t v = 0; v < nv; ++v) begin[v + 1] += begin[v];
  std::vector<uint32_t> nbr(begin[nv]);
  {
    std::vector<uint32_t> fill(begin.begin(), begin.end() - 1);
    for (const EdgeUse& e : edges) {
      nbr[fill[e.a]++] = e.b;
      nbr[fill[e.b]++] = e.a;
    }
  }
  std::vector<glm::vec3> next(nv);
  auto step = [&](float factor) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 4096), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t v = r.begin(); v < r.end(); ++v) {
        const uint32_t n0 = begin[v], n1 = begin[v + 1];
        if (boundary[v] || n0 == n1) {  // keep open borders where they are
          next[v] = positions[v];
          continue;
        }
        glm::vec3 avg(0.0f);
        for (uint32_t k = n0; k < n1; ++k) avg += positions[nbr[k]];
        avg /= float(n1 - n0);
        next[v] = positions[v] + factor * (avg - positions[v]);
      }
    });
    positions.swap(next);
  };
  // Taubin 1995: a shrinking step (lambda > 0) then an inflating one (mu < -lambda) acts as a
  // low-pass filter that removes noise without the shrinkage of plain Laplacian smoothing.
  for (int it = 0; it < options.iterations; ++it) {
    step(options.lambda);
    step(options.mu);
  }
}

void decimate(std::vector<glm::vec3>& positions, std::vector<glm::uvec3>& faces, size_t target_faces,
              size_t* dropped_faces) {
  if (target_faces == 0) throw FeatureError("decimation: the target face count must be at least 1");
  if (faces.size() <= target_faces) {
    if (dropped_faces) *dropped_faces = 0;
    return;
  }
  OmMesh mesh;
  mesh.request_vertex_status();
  mesh.request_edge_status();
  mesh.request_face_status();
  std::vector<OmMesh::VertexHandle> vh;
  vh.reserve(positions.size());
  for (const glm::vec3& p : positions) vh.push_back(mesh.add_vertex(OmMesh::Point(p.x, p.y, p.z)));
  size_t dropped = 0;
  {
    // OpenMesh prints a line per refused face; the count below says it once. (omerr is
    // OpenMesh's own process-wide switch: restored as found.)
    const bool was_enabled = omerr().is_enabled();
    omerr().disable();
    for (const glm::uvec3& f : faces)
      if (!mesh.add_face(vh[f.x], vh[f.y], vh[f.z]).is_valid()) ++dropped;  // non-manifold: OpenMesh refuses it
    if (was_enabled) omerr().enable();
  }
  if (dropped_faces) *dropped_faces = dropped;

  OpenMesh::Decimater::DecimaterT<OmMesh> decimater(mesh);
  OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle quadric;
  decimater.add(quadric);
  decimater.module(quadric).unset_max_err();  // the face count, not an error bound, stops it
  if (!decimater.initialize()) throw FeatureError("decimation: OpenMesh's decimater failed to initialize");
  decimater.decimate_to_faces(0, target_faces);
  mesh.garbage_collection();

  positions.clear();
  positions.reserve(mesh.n_vertices());
  for (const auto& v : mesh.vertices()) {
    const OmMesh::Point& p = mesh.point(v);
    positions.emplace_back(p[0], p[1], p[2]);
  }
  faces.clear();
  faces.reserve(mesh.n_faces());
  for (const auto& f : mesh.faces()) {
    glm::uvec3 t;
    int j = 0;
    for (const auto& v : mesh.fv_range(f)) {
      if (j < 3) t[j] = uint32_t(v.idx());
      ++j;
    }
    if (j == 3) faces.push_back(t);
  }
}

FeatureMesh prepare_feature_mesh(const FeatureMesh& mesh, const PrepOptions& options) {
  if (options.target_faces == 0 || mesh.face_count() <= options.target_faces) return mesh;
  std::vector<glm::vec3> positions = mesh.positions;
  std::vector<glm::uvec3> faces = mesh.faces;
  taubin_smooth(positions, faces, options.taubin);
  decimate(positions, faces, options.target_faces);
  taubin_smooth(positions, faces, options.taubin);
  if (faces.empty()) throw FeatureError("feature-mesh preparation left no faces (is the mesh manifold?)");
  return make_feature_mesh(std::move(positions), std::move(faces));
}

}  // namespace hardline
