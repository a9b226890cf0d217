#pragma once
// Feature-mesh preparation (paper §7.2): Taubin lambda|mu smoothing (Taubin 1995), quadric
// decimation to a target face count (OpenMesh Decimater with ModQuadricT), Taubin again.
// A big mesh gets a smaller, smoother feature mesh; lines are computed on it and drawn over
// the full mesh.
#include <cstddef>
#include <vector>

#include <glm/vec3.hpp>

#include "features/feature_mesh.h"

namespace hardline {

// Above this many faces a mesh gets a decimated feature mesh of this many faces: the
// per-frame pass is linear in faces, and 50k keeps it near a millisecond on 2 cores while
// keeping the folds of the shared meshes (buddha, dragon) that carry their lines.
constexpr size_t kDefaultFeatureFaces = 50'000;

struct TaubinOptions {
  int iterations = 10;    // lambda and mu steps each
  float lambda = 0.5f;
  float mu = -0.53f;      // pass-band k_PB = 1/lambda + 1/mu ~ 0.11 (Taubin's example values)
};

struct PrepOptions {
  size_t target_faces = kDefaultFeatureFaces;  // 0: keep the mesh as it is
  TaubinOptions taubin;
};

// In-place Taubin smoothing with uniform (umbrella) weights; boundary vertices stay put.
void taubin_smooth(std::vector<glm::vec3>& positions, const std::vector<glm::uvec3>& faces,
                   const TaubinOptions& options = {});

// Quadric-error decimation to at most `target_faces` faces (OpenMesh). Faces OpenMesh
// cannot take (non-manifold) are dropped; `dropped_faces` reports how many, if given.
void decimate(std::vector<glm::vec3>& positions, std::vector<glm::uvec3>& faces, size_t target_faces,
              size_t* dropped_faces = nullptr);

// The whole §7.2 chain when the mesh has more than target_faces faces; otherwise the mesh
// itself (no smoothing: small meshes are drawn as they are).
FeatureMesh prepare_feature_mesh(const FeatureMesh& mesh, const PrepOptions& options = {});

}  // namespace hardline
