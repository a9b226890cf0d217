#include <cmath>
#include <cstdint>
#include <vector>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "trace/sample_hash.h"

namespace hardline {
namespace {

// Every elementary interval of area 1/16 (16x1, 8x2, 4x4, 2x8, 1x16 cells) holds exactly one of
// a pixel's 16 AO points, whatever the pixel's shift: the (0,4,2)-net property.
TEST(SampleHash, SixteenStratifiedPointsFormANet) {
  for (uint32_t pixel = 0; pixel < 64; ++pixel) {
    const uint32_t seed = sample_seed(pixel, 3 * pixel + 1, 0, 1);
    for (int bits_u = 0; bits_u <= 4; ++bits_u) {
      const int cols = 1 << bits_u, rows = 16 / cols;
      std::vector<int> count(16, 0);
      for (uint32_t i = 0; i < 16; ++i) {
        const UnitSquarePoint p = stratified_point(i, seed);
        ASSERT_GE(p.u1, 0.0f); ASSERT_LT(p.u1, 1.0f);
        ASSERT_GE(p.u2, 0.0f); ASSERT_LT(p.u2, 1.0f);
        ++count[size_t(int(p.u1 * float(cols)) * rows + int(p.u2 * float(rows)))];
      }
      for (int c : count) EXPECT_EQ(c, 1) << "pixel " << pixel << ", " << cols << "x" << rows << " cells";
    }
  }
}

// The first half of the points is itself a net, so AO at half the rays (the reduced-quality
// bucket) stays stratified.
TEST(SampleHash, FirstEightPointsStratifyToo) {
  const uint32_t seed = sample_seed(7, 9, 0, 1);
  std::vector<int> count(8, 0);
  for (uint32_t i = 0; i < 8; ++i) {
    const UnitSquarePoint p = stratified_point(i, seed);
    ++count[size_t(int(p.u1 * 4.0f) * 2 + int(p.u2 * 2.0f))];
  }
  for (int c : count) EXPECT_EQ(c, 1);
}

// Cosine weighting: E[cos theta] = 2/3. Over many pixels, 16 stratified points estimate it with
// a third of the RMS error of 16 independent points (here: 0.017 against 0.059).
TEST(SampleHash, CosineHemisphereStaysAboveTheSurfaceAndStratifiesTheEstimate) {
  const glm::vec3 normals[] = {{0, 0, 1}, {0, 0, -1}, glm::normalize(glm::vec3{1, 2, -0.5f})};
  for (const glm::vec3& n : normals) {
    double stratified_sq = 0.0, independent_sq = 0.0;
    const int pixels = 1024;
    for (uint32_t pixel = 0; pixel < uint32_t(pixels); ++pixel) {
      const uint32_t seed = sample_seed(pixel, 11, 0, 1);
      double stratified = 0.0, independent = 0.0;
      for (uint32_t i = 0; i < 16; ++i) {
        const glm::vec3 d = cosine_hemisphere(n, stratified_point(i, seed));
        EXPECT_NEAR(glm::length(d), 1.0f, 1e-5f);
        EXPECT_GE(glm::dot(d, n), -1e-6f);
        stratified += glm::dot(d, n) / 16.0;
        const uint32_t s = sample_seed(pixel, 11, i, 1);
        const UnitSquarePoint random{to_unit_float(pcg_hash(s)), to_unit_float(pcg_hash(s ^ 0x9e3779b9u))};
        independent += glm::dot(cosine_hemisphere(n, random), n) / 16.0;
      }
      stratified_sq += (stratified - 2.0 / 3.0) * (stratified - 2.0 / 3.0);
      independent_sq += (independent - 2.0 / 3.0) * (independent - 2.0 / 3.0);
    }
    const double stratified_rms = std::sqrt(stratified_sq / pixels), independent_rms = std::sqrt(independent_sq / pixels);
    EXPECT_GT(independent_rms, 0.04);  // the reference estimator is as noisy as theory says (0.059)
    EXPECT_LT(stratified_rms, independent_rms / 3.0) << stratified_rms << " vs " << independent_rms;
  }
}

}  // namespace
}  // namespace hardline
