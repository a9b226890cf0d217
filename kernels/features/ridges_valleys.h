#pragma once
// Ridges and valleys: where k1 (the principal curvature of larger magnitude) is extremal
// along its own direction dir1 (D_dir1 k1 = 0), ridges where k1 > 0 is a maximum and
// valleys where k1 < 0 is a minimum, with |k1| above a threshold; per face, following
// rtsc's draw_face_ridges (after Ohtake et al. 2004). View-independent: compute once.
#include "features/curvature.h"
#include "features/feature_lines.h"

namespace hardline {

// Appends ridge (do_ridge) or valley segments of the whole mesh to `out`.
// Threshold on |k1| = thresholds.ridge_valley / curv.feature_size; strengths fade
// (k - t) / k from 0 at the threshold (rtsc draw_segment_ridge) when thresholds.faded.
void extract_ridges_valleys(const FeatureMesh& mesh, const CurvatureField& curv, const LineThresholds& thresholds,
                            bool do_ridge, FeatureLines& out);

}  // namespace hardline
