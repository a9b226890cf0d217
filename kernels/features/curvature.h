#pragma once
// Per-vertex principal curvatures and directions, and the derivative of curvature tensor
// C, by the per-face tensor fit of Rusinkiewicz 2004 ("Estimating Curvatures and Their
// Derivatives on Triangle Meshes", 3DPVT), weighted onto vertices by Voronoi corner
// areas, as in trimesh2's TriMesh_curvature.cc (need_curvatures, need_dcurv).
#include <vector>

#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "features/feature_mesh.h"

namespace hardline {

// Sign convention (trimesh2's): curvature is positive where the surface bends away from
// its normal, so a sphere with outward normals has k = +1/r. k1 is the principal
// curvature of larger magnitude (|k1| >= |k2|), dir1 its direction; dir2 = n x dir1.
struct CurvatureField {
  std::vector<float> k1, k2;
  std::vector<glm::vec3> dir1, dir2;
  // Derivative of the second fundamental form in the (dir1, dir2) frame:
  // {C111, C112, C122, C222}; dcurv[v].x is D_dir1 k1 (used by ridges), and the
  // directional derivative of normal curvature along w = (u, v) is
  // C111 u^3 + 3 C112 u^2 v + 3 C122 u v^2 + C222 v^3.
  std::vector<glm::vec4> dcurv;
  // rtsc's compute_feature_size: 1% of the radius of curvature at the 10th percentile of
  // |k1|, |k2| over the vertices, at most 5% of the bounding radius. Thresholds are
  // divided by it so they do not depend on the mesh's scale.
  float feature_size = 0.0f;
};

CurvatureField compute_curvature(const FeatureMesh& mesh);

// Just the feature size (exposed for tests and for callers that rescale thresholds).
float feature_size(const FeatureMesh& mesh, const CurvatureField& curv);

}  // namespace hardline
