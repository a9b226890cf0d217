#include "features/isolines.h"

#include <algorithm>
#include <cmath>

namespace hardline {

namespace {

// rtsc's faded alpha num / (den * fade + num), clamped; 1 when not fading.
inline float fade_strength(float num, float den, float fade) {
  if (fade <= 0.0f) return 1.0f;
  const float s = num / (den * fade + num);
  return std::isfinite(s) ? std::clamp(s, 0.0f, 1.0f) : 0.0f;
}

// v0's value has the opposite sign from v1's and v2's: the line crosses edges 01 and 02
// (rtsc draw_face_isoline2, linear zero finding).
void isoline_through(const IsolineInput& in, unsigned v0, unsigned v1, unsigned v2, FeatureType type,
                     std::vector<LineSegment>& out) {
  const float w10 = in.val[v0] / (in.val[v0] - in.val[v1]);
  const float w20 = in.val[v0] / (in.val[v0] - in.val[v2]);
  const glm::vec3 p1 = (1.0f - w10) * in.positions[v0] + w10 * in.positions[v1];
  const glm::vec3 p2 = (1.0f - w20) * in.positions[v0] + w20 * in.positions[v2];
  if (!in.test_num) {
    out.push_back({p1, p2, 1.0f, 1.0f, type});
    return;
  }
  const float n1 = (1.0f - w10) * in.test_num[v0] + w10 * in.test_num[v1];
  const float n2 = (1.0f - w20) * in.test_num[v0] + w20 * in.test_num[v2];
  float d1 = 1.0f, d2 = 1.0f;
  if (in.test_den) {
    d1 = (1.0f - w10) * in.test_den[v0] + w10 * in.test_den[v1];
    d2 = (1.0f - w20) * in.test_den[v0] + w20 * in.test_den[v2];
  }
  // The test num/den changes sign where num or den crosses zero along p1-p2.
  float z[2];
  int nz = 0;
  if ((n1 >= 0.0f) != (n2 >= 0.0f)) z[nz++] = n1 / (n1 - n2);
  if ((d1 >= 0.0f) != (d2 >= 0.0f)) z[nz++] = d1 / (d1 - d2);
  if (nz == 2 && z[1] < z[0]) std::swap(z[0], z[1]);
  bool valid = (n1 >= 0.0f) == (d1 >= 0.0f);
  float s0 = 0.0f;
  auto emit = [&](float sa, float sb) {
    if (sb <= sa) return;
    const float na = (1.0f - sa) * n1 + sa * n2, da = (1.0f - sa) * d1 + sa * d2;
    const float nb = (1.0f - sb) * n1 + sb * n2, db = (1.0f - sb) * d1 + sb * d2;
    out.push_back({(1.0f - sa) * p1 + sa * p2, (1.0f - sb) * p1 + sb * p2, fade_strength(na, da, in.fade),
                   fade_strength(nb, db, in.fade), type});
  };
  for (int i = 0; i < nz; ++i) {
    if (valid) emit(s0, z[i]);
    s0 = z[i];
    valid = !valid;
  }
  if (valid) emit(s0, 1.0f);
}

}  // namespace

void face_isoline(const IsolineInput& in, unsigned v0, unsigned v1, unsigned v2, FeatureType type,
                  std::vector<LineSegment>& out) {
  const float a = in.val[v0], b = in.val[v1], c = in.val[v2];
  if (!((a > 0.0f || b > 0.0f || c > 0.0f) && (a < 0.0f || b < 0.0f || c < 0.0f))) return;
  if (in.ndotv && in.ndotv[v0] <= 0.0f && in.ndotv[v1] <= 0.0f && in.ndotv[v2] <= 0.0f) return;  // back face
  if (in.test_num) {
    const float* n = in.test_num;
    if (!in.test_den) {
      if (n[v0] <= 0.0f && n[v1] <= 0.0f && n[v2] <= 0.0f) return;
    } else {
      const float* d = in.test_den;
      if (n[v0] <= 0.0f && d[v0] >= 0.0f && n[v1] <= 0.0f && d[v1] >= 0.0f && n[v2] <= 0.0f && d[v2] >= 0.0f) return;
      if (n[v0] >= 0.0f && d[v0] <= 0.0f && n[v1] >= 0.0f && d[v1] <= 0.0f && n[v2] >= 0.0f && d[v2] <= 0.0f) return;
    }
  }
  if ((a < 0.0f && b >= 0.0f && c >= 0.0f) || (a > 0.0f && b <= 0.0f && c <= 0.0f))
    isoline_through(in, v0, v1, v2, type, out);
  else if ((b < 0.0f && c >= 0.0f && a >= 0.0f) || (b > 0.0f && c <= 0.0f && a <= 0.0f))
    isoline_through(in, v1, v2, v0, type, out);
  else if ((c < 0.0f && a >= 0.0f && b >= 0.0f) || (c > 0.0f && a <= 0.0f && b <= 0.0f))
    isoline_through(in, v2, v0, v1, type, out);
}

}  // namespace hardline
