#pragma once
// The shared per-face extraction: zero crossings of a per-vertex scalar, interpolated
// linearly along the edges, kept only where a per-vertex test num/den is positive (split
// where the test changes sign), as rtsc's draw_face_isoline / draw_face_isoline2.
#include <vector>

#include <glm/vec3.hpp>

#include "features/feature_lines.h"

namespace hardline {

struct IsolineInput {
  const glm::vec3* positions = nullptr;
  const float* val = nullptr;       // the scalar whose zero set is drawn
  const float* test_num = nullptr;  // null: no test
  const float* test_den = nullptr;  // null: den = 1
  const float* ndotv = nullptr;     // for back-face culling; null: no culling
  float fade = 0.0f;                // strength = num / (den * fade + num); 0 gives 1
};

// Appends the segment pieces of face (v0, v1, v2) to `out` (0, 1 or 2 pieces).
void face_isoline(const IsolineInput& in, unsigned v0, unsigned v1, unsigned v2, FeatureType type,
                  std::vector<LineSegment>& out);

}  // namespace hardline
