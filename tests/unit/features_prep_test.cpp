// Feature-mesh preparation: Taubin smoothing and quadric decimation on a sphere.
#include <cmath>
#include <vector>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "analytic_meshes.h"
#include "features/feature_lines.h"
#include "features/mesh_prep.h"

namespace hardline {
namespace {

constexpr float kPi = 3.14159265358979f;

double volume(const std::vector<glm::vec3>& p, const std::vector<glm::uvec3>& f) {
  double v = 0.0;
  for (const glm::uvec3& t : f) v += double(glm::dot(p[t.x], glm::cross(p[t.y], p[t.z]))) / 6.0;
  return v;
}

// Distance from a point to a triangle (Ericson, Real-Time Collision Detection 5.1.5).
float point_triangle_distance(const glm::vec3& p, const glm::vec3& a, const glm::vec3& b, const glm::vec3& c) {
  const glm::vec3 ab = b - a, ac = c - a, ap = p - a;
  const float d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return glm::length(p - a);
  const glm::vec3 bp = p - b;
  const float d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return glm::length(p - b);
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return glm::length(p - (a + ab * (d1 / (d1 - d3))));
  const glm::vec3 cp = p - c;
  const float d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return glm::length(p - c);
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return glm::length(p - (a + ac * (d2 / (d2 - d6))));
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return glm::length(p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))));
  const float denom = 1.0f / (va + vb + vc);
  return glm::length(p - (a + ab * (vb * denom) + ac * (vc * denom)));
}

TEST(FeaturesPrep, TaubinKeepsSphereVolumeAndRemovesNoise) {
  const float r = 1.0f;
  FeatureMesh m = icosphere({0, 0, 0}, r, 4);
  std::vector<glm::vec3> p = m.positions;
  // Deterministic radial noise of +-2%.
  for (size_t i = 0; i < p.size(); ++i) {
    const double h = std::sin(double(i) * 12.9898) * 43758.5453;  // a hash, not a smooth pattern
    p[i] *= float(1.0 + 0.02 * (2.0 * (h - std::floor(h)) - 1.0));
  }
  const std::vector<glm::vec3> noisy = p;
  taubin_smooth(p, m.faces);
  const double sphere = 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(volume(p, m.faces), sphere, 0.01 * sphere);
  // Taubin is linear: smooth(noisy) - smooth(clean) is the smoothed noise; most of it goes.
  std::vector<glm::vec3> clean = m.positions;
  taubin_smooth(clean, m.faces);
  double before = 0.0, after = 0.0;
  for (size_t i = 0; i < p.size(); ++i) {
    before += double(glm::dot(noisy[i] - m.positions[i], noisy[i] - m.positions[i]));
    after += double(glm::dot(p[i] - clean[i], p[i] - clean[i]));
  }
  EXPECT_LT(std::sqrt(after), 0.5 * std::sqrt(before)) << "smoothing removes most of the noise";
  // Plain Laplacian smoothing (mu = 0) would shrink it: Taubin's point.
  std::vector<glm::vec3> q = m.positions;
  TaubinOptions laplace;
  laplace.mu = 0.0f;
  laplace.iterations = 20;
  taubin_smooth(q, m.faces, laplace);
  EXPECT_LT(volume(q, m.faces), 0.99 * sphere);
}

TEST(FeaturesPrep, DecimationHitsTheTargetWithBoundedHausdorffError) {
  const float r = 1.0f;
  const FeatureMesh m = icosphere({0, 0, 0}, r, 5);  // 20480 faces
  std::vector<glm::vec3> p = m.positions;
  std::vector<glm::uvec3> f = m.faces;
  const size_t target = 2000;
  size_t dropped = 99;
  decimate(p, f, target, &dropped);
  EXPECT_EQ(dropped, 0u);
  EXPECT_LE(f.size(), target);
  EXPECT_GE(f.size(), target - 2) << "a collapse removes two faces";
  // Decimated surface -> sphere: vertices, edge midpoints and centroids stay close.
  float max_err = 0.0f;
  for (const glm::uvec3& t : f)
    for (const glm::vec3& q : {p[t.x], 0.5f * (p[t.x] + p[t.y]), (p[t.x] + p[t.y] + p[t.z]) / 3.0f})
      max_err = std::max(max_err, std::fabs(glm::length(q) - r));
  // Sphere -> decimated surface: every original vertex near some face.
  float max_back = 0.0f;
  for (size_t i = 0; i < m.positions.size(); i += 3) {
    float best = 1e30f;
    for (const glm::uvec3& t : f) best = std::min(best, point_triangle_distance(m.positions[i], p[t.x], p[t.y], p[t.z]));
    max_back = std::max(max_back, best);
  }
  // A 2000-face sphere has edges ~0.09 r: its chords sag ~1e-3 r; allow a few times that.
  EXPECT_LT(max_err, 0.01f * r);
  EXPECT_LT(max_back, 0.01f * r);
}

TEST(FeaturesPrep, PrepareKeepsSmallMeshesAndShrinksBigOnes) {
  const FeatureMesh m = icosphere({0, 0, 0}, 1.0f, 4);  // 5120 faces
  PrepOptions keep;
  keep.target_faces = 10000;
  const FeatureMesh same = prepare_feature_mesh(m, keep);
  EXPECT_EQ(same.face_count(), m.face_count());
  EXPECT_EQ(same.positions, m.positions);
  PrepOptions shrink;
  shrink.target_faces = 1000;
  const FeatureMesh small = prepare_feature_mesh(m, shrink);
  EXPECT_LE(small.face_count(), 1000u);
  EXPECT_GE(small.face_count(), 998u);
  EXPECT_EQ(small.normals.size(), small.positions.size());
  std::vector<glm::vec3> sp = small.positions;
  std::vector<glm::uvec3> sf = small.faces;
  EXPECT_THROW(decimate(sp, sf, 0), FeatureError);
}

}  // namespace
}  // namespace hardline
