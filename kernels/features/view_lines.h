#pragma once
// The view-dependent lines, recomputed every frame from the cached curvature: contours
// (n.v = 0), suggestive contours (kr = 0 where D_w kr > 0) and suggestive highlights
// (kr = 0 where D_w kr < 0, DeCarlo & Rusinkiewicz 2007), with rtsc's per-view quantities
// (rtsc.cc compute_perview) and its thresholds and fading.
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

#include "features/curvature.h"
#include "features/feature_lines.h"

namespace hardline {

// Per-vertex values of one view, kept between frames so nothing is reallocated.
struct ViewScratch {
  std::vector<float> ndotv;   // n . v with v the unit vector towards the eye
  std::vector<float> kr;      // radial curvature times sin^2(theta) (rtsc's kr)
  std::vector<float> sc_num;  // suggestive-contour test numerator (den = ndotv)
  std::vector<float> sh_num;  // suggestive-highlight test numerator (den = ndotv)
  std::vector<uint8_t> sign;  // per vertex: 1 ndotv > 0, 2 ndotv < 0, 4 kr > 0, 8 kr < 0 (early face rejection)
  std::vector<std::vector<LineSegment>> chunks;  // per face block, concatenated in order
};

// Contours, suggestive contours and highlights for a pinhole at `eye`, whichever of them
// `types` asks for (Silhouette asks for contours; the visibility pass picks them out).
// Appends to `out` in face order, so the result is deterministic whatever the threads.
void extract_view_lines(const FeatureMesh& mesh, const CurvatureField& curv, const glm::vec3& eye,
                        FeatureTypeMask types, const LineThresholds& thresholds, ViewScratch& scratch,
                        FeatureLines& out);

// rtsc's per-vertex radial curvature kr (times sin^2 theta) and the D_w kr test numerator
// before thresholds, for one vertex; exposed for tests.
struct RadialCurvature {
  float ndotv, kr, dwkr;
};
RadialCurvature radial_curvature(const FeatureMesh& mesh, const CurvatureField& curv, unsigned vertex,
                                 const glm::vec3& eye);

}  // namespace hardline
