#pragma once
// The paper's square/diamond sampling pattern (§4.3) on an 8x8 base lattice:
//   level 0: (8i, 8j)                          squares of side 8
//   level 1: (8i+4, 8j+4)      square centres -> diamonds
//   level 2: (8i+4, 8j), (8i, 8j+4)   diamond centres -> squares of side 4
//   ... down to level 6 (spacing 1): seven levels, every pixel in exactly one.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace hardline {

constexpr int kPatternLevels = 7;
constexpr int kPatternBase = 8;

// The level of pixel (x, y), x, y >= 0.
inline int pattern_level(int x, int y) {
  if ((x & 7) == 0 && (y & 7) == 0) return 0;
  // The coarsest spacing s in {4, 2, 1} on which both coordinates lie.
  const int s = ((x | y) & 3) == 0 ? 4 : ((x | y) & 1) == 0 ? 2 : 1;
  const int coarse = s == 4 ? 1 : s == 2 ? 3 : 5;  // odd levels: centres of squares
  const bool both_odd = ((x / s) & 1) && ((y / s) & 1);
  return both_odd ? coarse : coarse + 1;  // even levels: centres of diamonds
}

// p_patt: 1 at level 0, falling linearly to 0 at the finest level.
inline float pattern_priority(int level) { return 1.0f - float(level) / float(kPatternLevels - 1); }

// Per-pixel levels of a frame, with the number of pixels on each level.
struct FractalPattern {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> level;  // row-major
  std::array<size_t, kPatternLevels> counts{};
};

FractalPattern make_fractal_pattern(int width, int height);

}  // namespace hardline
