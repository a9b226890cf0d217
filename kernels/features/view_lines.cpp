#include "features/view_lines.h"

#include <cmath>

#include <glm/geometric.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "features/isolines.h"

namespace hardline {

namespace {

constexpr size_t kVertexGrain = 4096;
constexpr size_t kFaceChunk = 8192;


}  // namespace

RadialCurvature radial_curvature(const FeatureMesh& mesh, const CurvatureField& curv, unsigned i,
                                 const glm::vec3& eye) {
  // rtsc compute_perview: with v the unit vector to the eye and (u, v) its tangential part
  // in the principal frame, kr sin^2(theta) = k1 u^2 + k2 v^2, and the D_w kr test value is
  // C(w,w,w)/|w|^2 - 2 (n.v) tr^2 with tr = (k2 - k1) u v / |w|^2 the radial torsion.
  const glm::vec3 d = glm::normalize(eye - mesh.positions[i]);
  const float ndotv = glm::dot(d, mesh.normals[i]);
  const float u = glm::dot(d, curv.dir1[i]), v = glm::dot(d, curv.dir2[i]);
  const float u2 = u * u, v2 = v * v;
  const float kr = curv.k1[i] * u2 + curv.k2[i] * v2;
  const glm::vec4& C = curv.dcurv[i];
  const float w2 = u2 + v2;
  float dwkr = 0.0f;
  if (w2 > 1e-12f) {  // looking straight down the normal, w and so D_w are undefined
    const float csc2 = 1.0f / w2;
    dwkr = (u2 * (u * C[0] + 3.0f * v * C[1]) + v2 * (3.0f * u * C[2] + v * C[3])) * csc2;
    const float tr = (curv.k2[i] - curv.k1[i]) * u * v * csc2;
    dwkr -= 2.0f * ndotv * tr * tr;
  }
  return {ndotv, kr, dwkr};
}

void extract_view_lines(const FeatureMesh& mesh, const CurvatureField& curv, const glm::vec3& eye,
                        FeatureTypeMask types, const LineThresholds& th, ViewScratch& s, FeatureLines& out) {
  const bool want_c = types & (bit(FeatureType::Contour) | bit(FeatureType::Silhouette));
  const bool want_sc = types & bit(FeatureType::Suggestive);
  const bool want_sh = types & bit(FeatureType::Highlight);
  if (!want_c && !want_sc && !want_sh) return;
  const bool need_kr = want_sc || want_sh;
  const size_t nv = mesh.vertex_count(), nf = mesh.face_count();
  s.ndotv.resize(nv);
  s.sign.resize(nv);
  if (need_kr) {
    s.kr.resize(nv);
    s.sc_num.resize(nv);
    s.sh_num.resize(nv);
  }
  const float fs2 = curv.feature_size * curv.feature_size;
  const float sc_thresh = th.suggestive / fs2, sh_thresh = th.highlight / fs2;

  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, kVertexGrain), [&](const tbb::blocked_range<size_t>& r) {
    if (!need_kr) {
      for (size_t i = r.begin(); i < r.end(); ++i) {
        const glm::vec3 d = eye - mesh.positions[i];
        const float n = glm::dot(d, mesh.normals[i]) / glm::length(d);
        s.ndotv[i] = n;
        s.sign[i] = uint8_t((n > 0.0f) | ((n < 0.0f) << 1));
      }
      return;
    }
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const RadialCurvature rc = radial_curvature(mesh, curv, unsigned(i), eye);
      s.ndotv[i] = rc.ndotv;
      s.kr[i] = rc.kr;
      // num/den > 0 with den = n.v: rtsc's sctest_num - scthresh * sctest_den.
      s.sc_num[i] = rc.dwkr - sc_thresh * rc.ndotv;
      s.sh_num[i] = -rc.dwkr - sh_thresh * rc.ndotv;
      s.sign[i] = uint8_t((rc.ndotv > 0.0f) | ((rc.ndotv < 0.0f) << 1) | ((rc.kr > 0.0f) << 2) | ((rc.kr < 0.0f) << 3));
    }
  });

  const float fade = th.faded ? th.fade / fs2 : 0.0f;
  IsolineInput contour{mesh.positions.data(), s.ndotv.data(), nullptr, nullptr, nullptr, 0.0f};
  IsolineInput sugg{mesh.positions.data(), s.kr.data(), s.sc_num.data(), s.ndotv.data(), s.ndotv.data(), fade};
  IsolineInput high{mesh.positions.data(), s.kr.data(), s.sh_num.data(), s.ndotv.data(), s.ndotv.data(), fade};

  const size_t chunks = (nf + kFaceChunk - 1) / kFaceChunk;
  s.chunks.resize(chunks);
  tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
    std::vector<LineSegment>& seg = s.chunks[ci];
    seg.clear();
    const size_t f0 = ci * kFaceChunk, f1 = std::min(nf, f0 + kFaceChunk);
    const uint8_t* sign = s.sign.data();
    const uint8_t want = uint8_t((want_c ? 3 : 0) | (need_kr ? 12 : 0));
    for (size_t fi = f0; fi < f1; ++fi) {
      const glm::uvec3 f = mesh.faces[fi];
      // Mixed signs of n.v (bits 1, 2) or of kr (bits 4, 8) over the face's vertices; most
      // faces have neither and cost three byte loads.
      const uint8_t m = uint8_t(sign[f.x] | sign[f.y] | sign[f.z]) & want;
      if ((m & 3) != 3 && (m & 12) != 12) continue;
      if ((m & 3) == 3) face_isoline(contour, f.x, f.y, f.z, FeatureType::Contour, seg);
      if ((m & 12) == 12) {
        if (want_sc) face_isoline(sugg, f.x, f.y, f.z, FeatureType::Suggestive, seg);
        if (want_sh) face_isoline(high, f.x, f.y, f.z, FeatureType::Highlight, seg);
      }
    }
  });
  for (const std::vector<LineSegment>& seg : s.chunks) out.append(seg);
}

}  // namespace hardline
