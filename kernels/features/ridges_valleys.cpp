#include "features/ridges_valleys.h"

#include <cmath>

#include <glm/geometric.hpp>
#include <tbb/parallel_for.h>

namespace hardline {

namespace {

constexpr size_t kFaceChunk = 8192;

struct RidgeContext {
  const FeatureMesh& m;
  const CurvatureField& c;
  float thresh;
  bool faded;
  FeatureType type;
};

// One segment from the crossing on edge v0-v1 to the crossing on v1-v2 (or to the face
// centre), strength from |k1| there less the threshold (rtsc draw_segment_ridge).
void ridge_segment(const RidgeContext& x, unsigned v0, unsigned v1, unsigned v2, float e0, float e1, float e2,
                   bool to_center, std::vector<LineSegment>& out) {
  const glm::vec3* P = x.m.positions.data();
  const float* K = x.c.k1.data();
  const float w10 = std::fabs(e0) / (std::fabs(e0) + std::fabs(e1));
  const glm::vec3 p01 = (1.0f - w10) * P[v0] + w10 * P[v1];
  float k01 = std::fabs((1.0f - w10) * K[v0] + w10 * K[v1]);
  glm::vec3 p12;
  float k12;
  if (to_center) {
    p12 = (P[v0] + P[v1] + P[v2]) / 3.0f;
    k12 = std::fabs(K[v0] + K[v1] + K[v2]) / 3.0f;
  } else {
    const float w21 = std::fabs(e1) / (std::fabs(e1) + std::fabs(e2));
    p12 = (1.0f - w21) * P[v1] + w21 * P[v2];
    k12 = std::fabs((1.0f - w21) * K[v1] + w21 * K[v2]);
  }
  k01 = std::max(0.0f, k01 - x.thresh);
  k12 = std::max(0.0f, k12 - x.thresh);
  if (k01 == 0.0f && k12 == 0.0f) return;  // below the threshold at both ends
  if (x.faded) {
    k01 /= k01 + x.thresh;
    k12 /= k12 + x.thresh;
  } else {
    k01 = k12 = 1.0f;
  }
  if (!std::isfinite(k01) || !std::isfinite(k12)) return;
  out.push_back({p01, p12, k01, k12, x.type});
}

// rtsc draw_face_ridges with its extremum test: tmax = +-(D_dir1 k1) dir1 points the way
// |k1| grows; a zero crossing is on an edge where the tmax of its ends point apart, and it
// is a maximum (ridge) / minimum (valley) if they point towards each other along the edge.
void face_ridges(const RidgeContext& x, unsigned v0, unsigned v1, unsigned v2, std::vector<LineSegment>& out) {
  const float* K = x.c.k1.data();
  const bool ridge = x.type == FeatureType::Ridge;
  if (ridge) {
    if (K[v0] <= 0.0f || K[v1] <= 0.0f || K[v2] <= 0.0f) return;
  } else {
    if (K[v0] >= 0.0f || K[v1] >= 0.0f || K[v2] >= 0.0f) return;
  }
  const float sign = ridge ? 1.0f : -1.0f;
  const float e0 = x.c.dcurv[v0][0], e1 = x.c.dcurv[v1][0], e2 = x.c.dcurv[v2][0];
  const glm::vec3 t0 = sign * e0 * x.c.dir1[v0];
  const glm::vec3 t1 = sign * e1 * x.c.dir1[v1];
  const glm::vec3 t2 = sign * e2 * x.c.dir1[v2];
  bool z01 = glm::dot(t0, t1) <= 0.0f;
  bool z12 = glm::dot(t1, t2) <= 0.0f;
  bool z20 = glm::dot(t2, t0) <= 0.0f;
  if (int(z01) + int(z12) + int(z20) < 2) return;
  const glm::vec3& p0 = x.m.positions[v0];
  const glm::vec3& p1 = x.m.positions[v1];
  const glm::vec3& p2 = x.m.positions[v2];
  z01 = z01 && (glm::dot(t0, p1 - p0) >= 0.0f || glm::dot(t1, p1 - p0) <= 0.0f);
  z12 = z12 && (glm::dot(t1, p2 - p1) >= 0.0f || glm::dot(t2, p2 - p1) <= 0.0f);
  z20 = z20 && (glm::dot(t2, p0 - p2) >= 0.0f || glm::dot(t0, p0 - p2) <= 0.0f);
  if (int(z01) + int(z12) + int(z20) < 2) return;
  if (!z01) {
    ridge_segment(x, v1, v2, v0, e1, e2, e0, false, out);
  } else if (!z12) {
    ridge_segment(x, v2, v0, v1, e2, e0, e1, false, out);
  } else if (!z20) {
    ridge_segment(x, v0, v1, v2, e0, e1, e2, false, out);
  } else {  // crossings on all three edges: join each to the centre
    ridge_segment(x, v1, v2, v0, e1, e2, e0, true, out);
    ridge_segment(x, v2, v0, v1, e2, e0, e1, true, out);
    ridge_segment(x, v0, v1, v2, e0, e1, e2, true, out);
  }
}

}  // namespace

void extract_ridges_valleys(const FeatureMesh& mesh, const CurvatureField& curv, const LineThresholds& th,
                            bool do_ridge, FeatureLines& out) {
  const RidgeContext x{mesh, curv, th.ridge_valley / curv.feature_size, th.faded,
                       do_ridge ? FeatureType::Ridge : FeatureType::Valley};
  const size_t nf = mesh.face_count();
  const size_t chunks = (nf + kFaceChunk - 1) / kFaceChunk;
  std::vector<std::vector<LineSegment>> parts(chunks);
  tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
    const size_t f1 = std::min(nf, (ci + 1) * kFaceChunk);
    for (size_t fi = ci * kFaceChunk; fi < f1; ++fi) {
      const glm::uvec3 f = mesh.faces[fi];
      face_ridges(x, f.x, f.y, f.z, parts[ci]);
    }
  });
  for (const auto& p : parts) out.append(p);
}

}  // namespace hardline
