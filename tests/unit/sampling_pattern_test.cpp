#include <gtest/gtest.h>

#include "sampling/fractal_pattern.h"

namespace hardline {
namespace {

TEST(FractalPattern, LevelsFollowTheSquareDiamondConstruction) {
  EXPECT_EQ(pattern_level(0, 0), 0);
  EXPECT_EQ(pattern_level(8, 16), 0);
  EXPECT_EQ(pattern_level(4, 4), 1);   // square centres
  EXPECT_EQ(pattern_level(4, 0), 2);   // diamond centres
  EXPECT_EQ(pattern_level(0, 4), 2);
  EXPECT_EQ(pattern_level(2, 2), 3);
  EXPECT_EQ(pattern_level(6, 2), 3);
  EXPECT_EQ(pattern_level(2, 0), 4);
  EXPECT_EQ(pattern_level(4, 2), 4);
  EXPECT_EQ(pattern_level(1, 1), 5);
  EXPECT_EQ(pattern_level(1, 0), 6);
  EXPECT_EQ(pattern_level(2, 1), 6);
}

TEST(FractalPattern, EveryPixelHasExactlyOneLevelAndCountsMatchTheLattice) {
  for (auto [w, h] : {std::pair{64, 48}, std::pair{61, 37}, std::pair{1, 1}, std::pair{9, 17}, std::pair{1023, 767}}) {
    const FractalPattern p = make_fractal_pattern(w, h);
    size_t total = 0;
    for (size_t c : p.counts) total += c;
    EXPECT_EQ(total, size_t(w) * size_t(h));
    // Lattice arithmetic: count(level) from the number of coordinates per residue class.
    auto n = [](int len, int step, int offset) { return offset >= len ? 0 : (len - 1 - offset) / step + 1; };
    const size_t l0 = size_t(n(w, 8, 0)) * size_t(n(h, 8, 0));
    const size_t l1 = size_t(n(w, 8, 4)) * size_t(n(h, 8, 4));
    const size_t l2 = size_t(n(w, 8, 4)) * size_t(n(h, 8, 0)) + size_t(n(w, 8, 0)) * size_t(n(h, 8, 4));
    const size_t l3 = size_t(n(w, 4, 2)) * size_t(n(h, 4, 2));
    const size_t l4 = size_t(n(w, 4, 2)) * size_t(n(h, 4, 0)) + size_t(n(w, 4, 0)) * size_t(n(h, 4, 2));
    const size_t l5 = size_t(n(w, 2, 1)) * size_t(n(h, 2, 1));
    const size_t l6 = size_t(n(w, 2, 1)) * size_t(n(h, 2, 0)) + size_t(n(w, 2, 0)) * size_t(n(h, 2, 1));
    EXPECT_EQ(p.counts[0], l0) << w << "x" << h;
    EXPECT_EQ(p.counts[1], l1) << w << "x" << h;
    EXPECT_EQ(p.counts[2], l2) << w << "x" << h;
    EXPECT_EQ(p.counts[3], l3) << w << "x" << h;
    EXPECT_EQ(p.counts[4], l4) << w << "x" << h;
    EXPECT_EQ(p.counts[5], l5) << w << "x" << h;
    EXPECT_EQ(p.counts[6], l6) << w << "x" << h;
  }
}

TEST(FractalPattern, PriorityFallsLinearlyFromOne) {
  EXPECT_FLOAT_EQ(pattern_priority(0), 1.0f);
  EXPECT_FLOAT_EQ(pattern_priority(6), 0.0f);
  for (int l = 1; l < kPatternLevels; ++l)
    EXPECT_NEAR(pattern_priority(l - 1) - pattern_priority(l), 1.0f / 6.0f, 1e-6f);
}

TEST(FractalPattern, RejectsEmptyFrames) { EXPECT_THROW(make_fractal_pattern(0, 5), std::invalid_argument); }

}  // namespace
}  // namespace hardline
