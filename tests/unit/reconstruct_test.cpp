#include <cmath>
#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "reconstruct/fractal_reconstruct.h"
#include "sampling/fractal_pattern.h"

namespace hardline {
namespace {

// An affine colour image: each channel linear in x and y.
void affine(int x, int y, float out[3]) {
  out[0] = 0.1f + 0.01f * float(x) - 0.004f * float(y);
  out[1] = 0.5f - 0.002f * float(x) + 0.007f * float(y);
  out[2] = 0.25f + 0.003f * float(x) + 0.001f * float(y);
}

SampleSet sample_affine(int w, int h, const std::function<bool(int, int)>& traced) {
  SampleSet s(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (traced(x, y)) {
        float v[3];
        affine(x, y, v);
        s.set(x, y, v, SampleState::Traced);
      }
  return s;
}

double max_error(const ImageRGBf& img) {
  double e = 0.0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      float v[3];
      affine(x, y, v);
      for (int c = 0; c < 3; ++c) e = std::max(e, double(std::fabs(img.pixel(x, y)[c] - v[c])));
    }
  return e;
}

constexpr double kExact = 2e-5;  // float rounding only

TEST(FractalReconstruct, AffineImageIsExactFromTheBaseLatticeAlone) {
  for (auto [w, h] : {std::pair{64, 48}, std::pair{61, 37}, std::pair{9, 9}, std::pair{100, 13}}) {
    SampleSet s = sample_affine(w, h, [](int x, int y) { return pattern_level(x, y) == 0; });
    ImageRGBf out;
    const ReconstructStats st = reconstruct_fractal(s, out);
    EXPECT_LT(max_error(out), kExact) << w << "x" << h;
    EXPECT_EQ(st.base_missing, 0u);
  }
}

TEST(FractalReconstruct, AffineImageIsExactFromEveryPrefixOfTheLevels) {
  for (int last = 0; last < kPatternLevels; ++last) {
    SampleSet s = sample_affine(77, 53, [&](int x, int y) { return pattern_level(x, y) <= last; });
    ImageRGBf out;
    reconstruct_fractal(s, out);
    EXPECT_LT(max_error(out), kExact) << "levels 0.." << last;
  }
}

TEST(FractalReconstruct, AffineImageIsExactFromRandomSetsCutInsideALevel) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 20; ++trial) {
    const int w = 20 + int(rng() % 90), h = 20 + int(rng() % 70);
    const int level = int(rng() % 6);
    const double keep = std::uniform_real_distribution<double>(0.0, 1.0)(rng);
    std::vector<uint8_t> mask(size_t(w) * size_t(h));
    for (auto& m : mask) m = std::uniform_real_distribution<double>(0.0, 1.0)(rng) < keep;
    // All of level 0, any of the levels below `level`, part of `level`, and scattered finer
    // samples (features) anywhere.
    SampleSet s = sample_affine(w, h, [&](int x, int y) {
      const int l = pattern_level(x, y);
      const bool m = mask[size_t(y) * size_t(w) + size_t(x)];
      return l == 0 || l < level || (l == level && m) || (l > level && m && (x * 7 + y * 3) % 11 == 0);
    });
    ImageRGBf out;
    reconstruct_fractal(s, out);
    EXPECT_LT(max_error(out), kExact) << "trial " << trial << " " << w << "x" << h;
  }
}

TEST(FractalReconstruct, FullySampledSetReconstructsToItself) {
  std::mt19937 rng(7);
  SampleSet s(33, 29);
  for (int y = 0; y < 29; ++y)
    for (int x = 0; x < 33; ++x) {
      const float v[3] = {float(rng() % 1000) / 999.0f, float(rng() % 1000) / 999.0f, 0.5f};
      s.set(x, y, v, SampleState::Traced);
    }
  ImageRGBf out;
  const ReconstructStats st = reconstruct_fractal(s, out);
  EXPECT_TRUE(out.rgb == s.values.rgb);
  EXPECT_EQ(st.interpolated, 0u);
}

TEST(FractalReconstruct, BackgroundPixelsAreKeptAndCountAsKnown) {
  SampleSet s = sample_affine(40, 40, [](int x, int y) { return pattern_level(x, y) == 0 && x < 20; });
  const float bg[3] = {0.9f, 0.1f, 0.1f};
  for (int y = 0; y < 40; ++y)
    for (int x = 20; x < 40; ++x) s.set(x, y, bg, SampleState::Background);
  ImageRGBf out;
  reconstruct_fractal(s, out);
  for (int y = 0; y < 40; ++y)
    for (int x = 20; x < 40; ++x) ASSERT_EQ(out.pixel(x, y)[0], 0.9f);
  float v[3];
  affine(3, 5, v);
  EXPECT_NEAR(out.pixel(3, 5)[0], v[0], kExact);
}

TEST(FractalReconstruct, TracedFinePixelSteersItsNeighbours) {
  // A black image with one bright traced level-3 pixel: the shapes it is a vertex of get
  // their other anchors filled from the coarser level, so its neighbours see it; a finest
  // (level-6) sample is a vertex of nothing and shows only in itself.
  SampleSet s(32, 32);
  const float zero[3] = {0, 0, 0}, one[3] = {1, 1, 1};
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      if (pattern_level(x, y) == 0) s.set(x, y, zero, SampleState::Traced);
  ASSERT_EQ(pattern_level(10, 10), 3);
  s.set(10, 10, one, SampleState::Traced);
  ASSERT_EQ(pattern_level(21, 20), 6);
  s.set(21, 20, one, SampleState::Traced);
  ImageRGBf out;
  const ReconstructStats st = reconstruct_fractal(s, out);
  EXPECT_GT(st.anchors_filled, 0u);
  EXPECT_EQ(out.pixel(10, 10)[0], 1.0f);
  for (auto [x, y] : {std::pair{11, 11}, std::pair{9, 10}, std::pair{10, 11}, std::pair{9, 9}})
    EXPECT_GT(out.pixel(x, y)[0], 0.1f) << x << "," << y;
  EXPECT_EQ(out.pixel(21, 20)[0], 1.0f);
  EXPECT_EQ(out.pixel(22, 20)[0], 0.0f);
  EXPECT_EQ(out.pixel(28, 28)[0], 0.0f);
}

TEST(FractalReconstruct, InvalidSetMissingBaseSamplesStillGivesAFrame) {
  SampleSet s = sample_affine(40, 30, [](int x, int y) { return pattern_level(x, y) == 0 && !(x == 16 && y == 8); });
  ImageRGBf out;
  const ReconstructStats st = reconstruct_fractal(s, out);
  EXPECT_EQ(st.base_missing, 1u);
  SampleSet empty(16, 16);
  const ReconstructStats st2 = reconstruct_fractal(empty, out);
  EXPECT_EQ(out.width, 16);
  EXPECT_GT(st2.base_missing, 0u);
  for (float v : out.rgb) EXPECT_TRUE(std::isfinite(v));
}

}  // namespace
}  // namespace hardline
