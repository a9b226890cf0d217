// The feature buffer: coverage, the linear falloff around lines, priorities, primary marks.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "featurebuf/feature_buffer.h"
#include "features/visibility.h"
#include "trace/camera.h"

namespace hardline {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int W = 64, H = 48;

// A depth buffer with an object (depth 1) in x in [8, 56), y in [8, 40), background elsewhere.
DepthBuffer box_coverage() {
  DepthBuffer d;
  d.width = W;
  d.height = H;
  d.depth.assign(size_t(W) * H, kInf);
  for (int y = 8; y < 40; ++y)
    for (int x = 8; x < 56; ++x) d.depth[size_t(y) * W + size_t(x)] = 1.0f;
  return d;
}

Camera front_camera() {
  Camera c;
  c.eye = {0.0f, 0.0f, 5.0f};
  c.target = {0.0f, 0.0f, 0.0f};
  return c;
}

// The world point that projects to pixel position (px, py) at depth z.
glm::vec3 unproject(const Camera& cam, float px, float py, float z = 4.0f) {
  const PinholeRays rays(cam, W, H);
  return rays.origin + rays.direction(px, py) * z;
}

LineSegment screen_line(const Camera& cam, glm::vec2 a, glm::vec2 b, FeatureType type, float sa = 1.0f,
                        float sb = 1.0f) {
  return {unproject(cam, a.x, a.y), unproject(cam, b.x, b.y), sa, sb, type};
}

FeatureBufferOptions unscaled(float falloff) {
  FeatureBufferOptions o;
  o.scale = 1;
  o.falloff_px = falloff;
  o.coverage_dilation = 1;
  return o;
}

float at(const FeatureBuffer& fb, int x, int y) { return fb.p_feat[size_t(y) * size_t(fb.width) + size_t(x)]; }
bool primary_at(const FeatureBuffer& fb, int x, int y) { return fb.primary[size_t(y) * size_t(fb.width) + size_t(x)]; }

TEST(FeatureBuffer, BackgroundStaysMinusOneAndCoverageIsDilatedByOnePixel) {
  const Camera cam = front_camera();
  FeatureLines none;
  const FeatureBuffer fb = build_feature_buffer(box_coverage(), cam, none, FeaturePriorities{}, W, H, unscaled(4.0f));
  ASSERT_EQ(fb.width, W);
  ASSERT_EQ(fb.height, H);
  EXPECT_EQ(at(fb, 2, 2), -1.0f);
  EXPECT_EQ(at(fb, 6, 24), -1.0f);
  EXPECT_EQ(at(fb, 7, 24), 0.0f);   // one pixel of growth
  EXPECT_EQ(at(fb, 7, 7), 0.0f);    // diagonally too (a box, not a cross)
  EXPECT_EQ(at(fb, 56, 40), 0.0f);
  EXPECT_EQ(at(fb, 57, 40), -1.0f);
  EXPECT_EQ(at(fb, 30, 20), 0.0f);
  EXPECT_EQ(fb.classify(2, 2), PixelClass::Background);
  EXPECT_EQ(fb.classify(30, 20), PixelClass::Homogeneous);
}

TEST(FeatureBuffer, KnownLineLandsOnItsPixelsWithLinearFalloff) {
  const Camera cam = front_camera();
  const float R = 4.0f;
  FeaturePriorities prio;
  const float p = prio.of(FeatureType::Ridge);
  ASSERT_GT(p, 0.0f);
  ASSERT_LT(p, 1.0f);
  FeatureLines lines;
  lines.add(screen_line(cam, {20.0f, 24.5f}, {44.0f, 24.5f}, FeatureType::Ridge));
  const FeatureBuffer fb = build_feature_buffer(box_coverage(), cam, lines, prio, W, H, unscaled(R));
  for (int x = 21; x <= 43; ++x)
    for (int k = -5; k <= 5; ++k) {
      const float d = float(std::abs(k));  // pixel centres lie at y + 0.5
      const float want = d < R ? p * (1.0f - d / R) : 0.0f;
      EXPECT_NEAR(at(fb, x, 24 + k), want, 1e-4f) << x << "," << 24 + k;
    }
  // Past the end the distance is to the end point.
  const float d_end = std::hypot(46.5f - 44.0f, 0.0f);
  EXPECT_NEAR(at(fb, 46, 24), p * (1.0f - d_end / R), 1e-4f);
  EXPECT_NEAR(at(fb, 46, 25), p * (1.0f - std::hypot(2.5f, 1.0f) / R), 1e-4f);
  EXPECT_EQ(at(fb, 49, 24), 0.0f);
  // A secondary line marks no primary pixels.
  for (uint8_t m : fb.primary) EXPECT_EQ(m, 0);
  EXPECT_EQ(fb.classify(30, 24), PixelClass::Secondary);
}

TEST(FeatureBuffer, StrengthIsInterpolatedAlongTheLine) {
  const Camera cam = front_camera();
  FeaturePriorities prio;
  const float p = prio.of(FeatureType::Suggestive);
  FeatureLines lines;
  lines.add(screen_line(cam, {20.0f, 24.5f}, {40.0f, 24.5f}, FeatureType::Suggestive, 0.0f, 1.0f));
  const FeatureBuffer fb = build_feature_buffer(box_coverage(), cam, lines, prio, W, H, unscaled(4.0f));
  for (int x = 21; x < 40; ++x) EXPECT_NEAR(at(fb, x, 24), p * (float(x) + 0.5f - 20.0f) / 20.0f, 1e-4f) << x;
}

TEST(FeatureBuffer, TypeWithPriorityZeroIsNotDrawn) {
  const Camera cam = front_camera();
  FeaturePriorities prio;
  prio.p[size_t(FeatureType::Valley)] = 0.0f;
  FeatureLines lines;
  lines.add(screen_line(cam, {20.0f, 20.5f}, {44.0f, 20.5f}, FeatureType::Valley));
  lines.add(screen_line(cam, {20.0f, 30.5f}, {44.0f, 30.5f}, FeatureType::Ridge));
  const FeatureBuffer fb = build_feature_buffer(box_coverage(), cam, lines, prio, W, H, unscaled(3.0f));
  for (int x = 16; x < 48; ++x) EXPECT_EQ(at(fb, x, 20), 0.0f) << x;
  EXPECT_GT(at(fb, 30, 30), 0.0f);
  EXPECT_EQ(prio.enabled() & bit(FeatureType::Valley), 0u);
}

TEST(FeatureBuffer, LinesNeverPaintBackground) {
  const Camera cam = front_camera();
  FeatureLines lines;
  lines.add(screen_line(cam, {2.0f, 24.5f}, {30.0f, 24.5f}, FeatureType::Contour));
  const FeatureBuffer fb = build_feature_buffer(box_coverage(), cam, lines, FeaturePriorities{}, W, H, unscaled(4.0f));
  for (int x = 0; x < 7; ++x) EXPECT_EQ(at(fb, x, 24), -1.0f) << x;
  EXPECT_NEAR(at(fb, 20, 24), 1.0f, 1e-4f);
}

TEST(FeatureBuffer, PrimaryMarksOnlyNearContourLines) {
  const Camera cam = front_camera();
  FeatureLines lines;
  lines.add(screen_line(cam, {16.0f, 16.5f}, {48.0f, 16.5f}, FeatureType::Contour));
  lines.add(screen_line(cam, {16.0f, 30.5f}, {48.0f, 30.5f}, FeatureType::Silhouette));
  lines.add(screen_line(cam, {16.0f, 23.5f}, {48.0f, 23.5f}, FeatureType::Suggestive));
  const FeatureBuffer fb = build_feature_buffer(box_coverage(), cam, lines, FeaturePriorities{}, W, H, unscaled(4.0f));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      // Within 0.75 pixel: the line's row, and half a pixel past either end.
      const bool on_primary_line = (y == 16 || y == 30) && x >= 15 && x <= 48;
      EXPECT_EQ(primary_at(fb, x, y), on_primary_line) << x << "," << y;
    }
  EXPECT_EQ(fb.classify(30, 16), PixelClass::Primary);
  EXPECT_EQ(fb.classify(30, 17), PixelClass::Secondary);  // in the falloff, not on the line
  EXPECT_EQ(fb.classify(30, 23), PixelClass::Secondary);
  // A contour whose priority is below 1 is not a primary feature.
  FeaturePriorities weak;
  weak.p[size_t(FeatureType::Contour)] = 0.8f;
  FeatureLines one;
  one.add(lines.segments[0]);
  const FeatureBuffer fb2 = build_feature_buffer(box_coverage(), cam, one, weak, W, H, unscaled(4.0f));
  for (uint8_t m : fb2.primary) EXPECT_EQ(m, 0);
}

// The buffer's splat against the plain loop over each line's bounding box (the original
// implementation): the same bits for lines in every direction, long and short.
TEST(FeatureBuffer, SplatMatchesTheBruteForceLoopBitForBit) {
  const Camera cam = front_camera();
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ux(-6.0f, float(W) + 6.0f), uy(-6.0f, float(H) + 6.0f), u01(0.0f, 1.0f);
  FeatureLines lines;
  for (int i = 0; i < 300; ++i) {
    glm::vec2 a{ux(rng), uy(rng)}, b;
    switch (i % 4) {
      case 0: b = {ux(rng), uy(rng)}; break;                               // long, any direction
      case 1: b = a + glm::vec2(u01(rng) * 3.0f, u01(rng) * 3.0f - 1.5f); break;  // short
      case 2: b = {a.x + 20.0f * u01(rng), a.y + 1e-3f * u01(rng)}; break;  // nearly horizontal
      default: b = {a.x + 1e-3f * u01(rng), a.y + 20.0f * u01(rng)}; break; // nearly vertical
    }
    lines.add(screen_line(cam, a, b, FeatureType(i % kFeatureTypeCount), u01(rng), u01(rng)));
  }
  for (const float falloff : {1.0f, 3.0f, 6.0f, 11.0f}) {
    const FeatureBufferOptions opt = unscaled(falloff);
    const FeaturePriorities prio;
    const FeatureBuffer fb = build_feature_buffer(box_coverage(), cam, lines, prio, W, H, opt);
    // The reference: brute force over every line's bounding box.
    FeatureBuffer ref = build_feature_buffer(box_coverage(), cam, FeatureLines{}, prio, W, H, opt);
    const ScreenProjection proj(cam, W, H);
    const float radius = std::max(1.0f, opt.falloff_px / float(opt.scale));
    for (const LineSegment& s : lines.segments) {
      const float p = prio.of(s.type);
      if (p <= 0.0f) continue;
      glm::vec2 a, b;
      float da, db;
      if (!proj.project(s.a, a, da) || !proj.project(s.b, b, db)) continue;
      const bool primary = (s.type == FeatureType::Contour || s.type == FeatureType::Silhouette) && p >= 1.0f;
      const float pa = p * std::clamp(s.strength_a, 0.0f, 1.0f), pb = p * std::clamp(s.strength_b, 0.0f, 1.0f);
      const int x0 = std::max(0, int(std::floor(std::min(a.x, b.x) - radius)));
      const int x1 = std::min(W - 1, int(std::ceil(std::max(a.x, b.x) + radius)));
      const int y0 = std::max(0, int(std::floor(std::min(a.y, b.y) - radius)));
      const int y1 = std::min(H - 1, int(std::ceil(std::max(a.y, b.y) + radius)));
      const glm::vec2 ab = b - a;
      const float len2 = glm::dot(ab, ab);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const glm::vec2 q{float(x) + 0.5f, float(y) + 0.5f};
          const float t = len2 > 0.0f ? std::clamp(glm::dot(q - a, ab) / len2, 0.0f, 1.0f) : 0.0f;
          const float d = glm::length(q - (a + t * ab));
          if (d >= radius) continue;
          const size_t i = size_t(y) * size_t(W) + size_t(x);
          if (ref.p_feat[i] < 0.0f) continue;
          ref.p_feat[i] = std::max(ref.p_feat[i], (pa + (pb - pa) * t) * (1.0f - d / radius));
          if (primary && d <= 0.75f) ref.primary[i] = 1;
        }
    }
    ASSERT_TRUE(fb.p_feat == ref.p_feat) << "falloff " << falloff;
    ASSERT_TRUE(fb.primary == ref.primary) << "falloff " << falloff;
  }
}

TEST(FeatureBuffer, FramePFeatIsTheNearestBufferPixel) {
  const Camera cam = front_camera();
  for (auto [fw, fh, scale] : {std::tuple{128, 96, 2}, std::tuple{127, 95, 2}, std::tuple{190, 143, 3}, std::tuple{64, 48, 1}}) {
    const int bw = (fw + scale - 1) / scale, bh = (fh + scale - 1) / scale;
    DepthBuffer cov;
    cov.width = bw;
    cov.height = bh;
    cov.depth.assign(size_t(bw) * bh, kInf);
    for (int y = 0; y < bh; ++y)
      for (int x = 0; x < bw; ++x)
        if ((x * 7 + y * 3) % 5 != 0) cov.depth[size_t(y) * bw + size_t(x)] = 1.0f;
    FeatureBufferOptions opt;
    opt.scale = scale;
    opt.coverage_dilation = 0;
    const FeatureBuffer fb = build_feature_buffer(cov, cam, FeatureLines{}, FeaturePriorities{}, fw, fh, opt);
    const std::vector<float> pf = fb.frame_p_feat();
    ASSERT_EQ(pf.size(), size_t(fw) * size_t(fh));
    for (int y = 0; y < fh; ++y)
      for (int x = 0; x < fw; ++x) ASSERT_EQ(pf[size_t(y) * fw + size_t(x)], fb.at_frame(x, y)) << x << "," << y;
  }
}


TEST(FeatureBuffer, CoverageDilationIsABoxOfRadiusR) {
  const Camera cam = front_camera();
  std::mt19937 rng(11);
  DepthBuffer cov;
  cov.width = W;
  cov.height = H;
  cov.depth.assign(size_t(W) * H, kInf);
  for (float& d : cov.depth)
    if (rng() % 17 == 0) d = 1.0f;
  for (int r : {0, 1, 2, 3}) {
    FeatureBufferOptions opt = unscaled(4.0f);
    opt.coverage_dilation = r;
    const FeatureBuffer fb = build_feature_buffer(cov, cam, FeatureLines{}, FeaturePriorities{}, W, H, opt);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        bool object = false;
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx) object = object || !cov.background(x + dx, y + dy);
        ASSERT_EQ(at(fb, x, y), object ? 0.0f : -1.0f) << "r " << r << " at " << x << "," << y;
      }
  }
}

}  // namespace
}  // namespace hardline
