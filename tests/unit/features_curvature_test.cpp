// Curvature, its derivative, ridges and valleys on analytic shapes meshed here.
#include <cmath>
#include <vector>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "analytic_meshes.h"
#include "features/curvature.h"
#include "features/ridges_valleys.h"

namespace hardline {
namespace {

constexpr float kPi = 3.14159265358979f;

TEST(FeaturesCurvature, SphereIsOneOverRadiusEverywhere) {
  const float r = 2.0f;
  const FeatureMesh m = icosphere({0.5f, -1.0f, 3.0f}, r, 5);
  const CurvatureField c = compute_curvature(m);
  ASSERT_EQ(c.k1.size(), m.vertex_count());
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    EXPECT_NEAR(c.k1[v], 1.0f / r, 0.01f / r) << "vertex " << v;
    EXPECT_NEAR(c.k2[v], 1.0f / r, 0.01f / r) << "vertex " << v;
    // The derivative of curvature vanishes on a sphere (small against k / edge length).
    for (int j = 0; j < 4; ++j) EXPECT_LT(std::fabs(c.dcurv[v][j]), 0.05f / (r * r)) << "vertex " << v;
    EXPECT_NEAR(glm::dot(c.dir1[v], m.normals[v]), 0.0f, 1e-4f);
    EXPECT_NEAR(glm::dot(c.dir1[v], c.dir2[v]), 0.0f, 1e-4f);
  }
  // rtsc's feature size: 1% of the radius of curvature.
  EXPECT_NEAR(c.feature_size, 0.01f * r, 1e-3f * r);
}

TEST(FeaturesCurvature, CylinderDirectionsAndCurvaturesAreExact) {
  const float r = 0.5f;
  const int rings = 40;
  const FeatureMesh m = cylinder(r, 1.0f, 96, rings);
  const CurvatureField c = compute_curvature(m);
  int checked = 0;
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    if (std::fabs(m.positions[v].y) > 0.85f) continue;  // the open rims have one-sided fits
    ++checked;
    EXPECT_NEAR(c.k1[v], 1.0f / r, 0.01f / r) << "vertex " << v;
    EXPECT_NEAR(c.k2[v], 0.0f, 0.01f / r) << "vertex " << v;
    EXPECT_LT(std::fabs(c.dir1[v].y), 0.01f) << "dir1 goes around the axis";
    EXPECT_GT(std::fabs(c.dir2[v].y), 0.9999f) << "dir2 runs along the axis";
  }
  EXPECT_GT(checked, 1000);
}

TEST(FeaturesCurvature, TorusMatchesAnalyticCurvatures) {
  const float R = 1.0f, a = 0.3f;
  const FeatureMesh m = torus(R, a, 96, 256);
  const CurvatureField c = compute_curvature(m);
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const glm::vec3 p = m.positions[v];
    const float rho = std::sqrt(p.x * p.x + p.z * p.z);
    const float cos_phi = (rho - R) / a;  // phi = 0 on the outer equator
    const float k_tube = 1.0f / a, k_par = cos_phi / (R + a * cos_phi);
    EXPECT_NEAR(c.k1[v], k_tube, 0.02f * k_tube) << "vertex " << v;
    EXPECT_NEAR(c.k2[v], k_par, 0.02f * k_tube) << "vertex " << v;
  }
}

TEST(FeaturesRidges, SphereHasNoRidgesOrValleys) {
  const FeatureMesh m = icosphere({0, 0, 0}, 1.0f, 5);
  const CurvatureField c = compute_curvature(m);
  FeatureLines lines;
  extract_ridges_valleys(m, c, LineThresholds{}, true, lines);
  extract_ridges_valleys(m, c, LineThresholds{}, false, lines);
  EXPECT_EQ(lines.segments.size(), 0u);
}

// Profile of a torus whose tube is bean-shaped: a sharp convex rim outside (t = 0) and a
// dent towards the axis (t = pi), so the outer equator is a ridge and the inner one a valley.
// (A round torus has constant |k1| = 1/a: its ridges are degenerate, see the report.)
struct Bean {
  float R = 2.0f, b = 0.5f, c = 0.5f, d = 0.25f;
  glm::vec2 at(float t) const { return {R + b * std::cos(t) + d * std::cos(2 * t), c * std::sin(t)}; }
  // Meridian curvature (signed, positive where convex) and parallel curvature.
  void curvatures(float t, float& km, float& kp) const {
    const float x1 = -b * std::sin(t) - 2 * d * std::sin(2 * t), x2 = -b * std::cos(t) - 4 * d * std::cos(2 * t);
    const float y1 = c * std::cos(t), y2 = -c * std::sin(t);
    const float s = std::sqrt(x1 * x1 + y1 * y1);
    km = (x1 * y2 - y1 * x2) / (s * s * s);
    kp = (y1 / s) / at(t).x;  // outward normal's radial part over the radius
  }
};

// Parameter of the profile point nearest to (rho, y): a coarse scan, then a fine one around it.
float nearest_t(const Bean& bean, float rho, float y) {
  auto dist2 = [&](float t) {
    const glm::vec2 q = bean.at(t);
    return (q.x - rho) * (q.x - rho) + (q.y - y) * (q.y - y);
  };
  const float step = 2 * kPi / 1000.0f;
  float best = 0.0f;
  for (int i = 1; i < 1000; ++i)
    if (dist2(step * float(i)) < dist2(best)) best = step * float(i);
  const float c = best;
  for (int i = -100; i <= 100; ++i) {
    const float t = c + step * float(i) / 50.0f;
    if (dist2(t) < dist2(best)) best = t;
  }
  return std::fmod(best + 2 * kPi, 2 * kPi);
}

float angle_distance(float a, float b) {
  float d = std::fmod(std::fabs(a - b), 2 * kPi);
  return std::min(d, 2 * kPi - d);
}

TEST(FeaturesRidges, BeanTorusRidgeOnOuterEquatorValleyOnInner) {
  const Bean bean;
  const FeatureMesh m = revolve_closed_profile([&](float t) { return bean.at(t); }, 160, 240);
  const CurvatureField c = compute_curvature(m);
  // Sign convention: convex outer rim has positive curvature.
  float km0, kp0, kmpi, kppi;
  bean.curvatures(0.0f, km0, kp0);
  bean.curvatures(kPi, kmpi, kppi);
  ASSERT_GT(km0, 0.0f);
  ASSERT_LT(kmpi, 0.0f);
  // Analytic extrema of the larger-magnitude curvature along the profile.
  std::vector<float> ridge_t, valley_t;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    float km[3], kp;
    for (int j = -1; j <= 1; ++j) bean.curvatures(2 * kPi * float(i + j) / float(n), km[j + 1], kp);
    if (std::fabs(km[1]) < std::fabs(kp)) continue;
    if (km[1] > 0 && km[1] >= km[0] && km[1] >= km[2]) ridge_t.push_back(2 * kPi * float(i) / float(n));
    if (km[1] < 0 && km[1] <= km[0] && km[1] <= km[2]) valley_t.push_back(2 * kPi * float(i) / float(n));
  }
  ASSERT_FALSE(ridge_t.empty());
  ASSERT_FALSE(valley_t.empty());

  LineThresholds th;
  th.ridge_valley = 1.0f * c.feature_size;  // |k1| > 1: the dent (|k| = 2) passes, noise does not
  FeatureLines ridges, valleys;
  extract_ridges_valleys(m, c, th, true, ridges);
  extract_ridges_valleys(m, c, th, false, valleys);
  ASSERT_GT(ridges.segments.size(), 100u);
  ASSERT_GT(valleys.segments.size(), 100u);

  const float tol = 0.06f;  // radians along the profile (~ 1.5 profile edges)
  auto check = [&](const FeatureLines& lines, const std::vector<float>& analytic, float equator_t,
                   const char* what) {
    std::vector<int> covered(72, 0);
    for (const LineSegment& s : lines.segments)
      for (const glm::vec3& p : {s.a, s.b}) {
        const float rho = std::sqrt(p.x * p.x + p.z * p.z);
        const float t = nearest_t(bean, rho, p.y);
        float best = 1e9f;
        for (float at : analytic) best = std::min(best, angle_distance(t, at));
        EXPECT_LT(best, tol) << what << " point at profile t=" << t << " is off every analytic " << what;
        if (angle_distance(t, equator_t) < tol) {
          const float phi = std::atan2(p.z, p.x) + kPi;
          covered[std::min(71, int(phi / (2 * kPi) * 72.0f))] = 1;
        }
      }
    int n_cov = 0;
    for (int v : covered) n_cov += v;
    EXPECT_GE(n_cov, 68) << what << " covers " << n_cov << "/72 of the equator";
  };
  check(ridges, ridge_t, 0.0f, "ridge");
  check(valleys, valley_t, kPi, "valley");
}

TEST(FeaturesRidges, HeightFieldRidgesOnCrestsValleysInTroughs) {
  // z = sin x: k = sin x / (1 + cos^2 x)^1.5 along x, 0 along y; extremal at the crests
  // (x = pi/2 + 2 pi k, ridges) and troughs (x = 3 pi/2 + 2 pi k, valleys).
  const FeatureMesh m = height_field([](float x, float) { return std::sin(x); }, {0.0f, -2.0f}, {4 * kPi, 2.0f}, 400, 100);
  const CurvatureField c = compute_curvature(m);
  FeatureLines ridges, valleys;
  extract_ridges_valleys(m, c, LineThresholds{}, true, ridges);
  extract_ridges_valleys(m, c, LineThresholds{}, false, valleys);
  auto check = [&](const FeatureLines& lines, float x0, const char* what) {
    ASSERT_GT(lines.segments.size(), 50u) << what;
    std::vector<int> covered(2 * 40, 0);
    for (const LineSegment& s : lines.segments)
      for (const glm::vec3& p : {s.a, s.b}) {
        const float k = std::round((p.x - x0) / (2 * kPi));
        EXPECT_NEAR(p.x, x0 + 2 * kPi * k, 0.05f) << what << " at x=" << p.x;
        if (std::fabs(p.y) < 1.9f && k >= 0 && k <= 1)
          covered[int(k) * 40 + std::min(39, int((p.y + 1.9f) / 3.8f * 40.0f))] = 1;
      }
    int n_cov = 0;
    for (int v : covered) n_cov += v;
    EXPECT_GE(n_cov, 76) << what << " lines cover " << n_cov << "/80 of their analytic length";
  };
  check(ridges, kPi / 2, "ridge");
  check(valleys, 3 * kPi / 2, "valley");
}

}  // namespace
}  // namespace hardline
