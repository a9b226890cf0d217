#include "sampling/fractal_pattern.h"

#include <stdexcept>
#include <string>

namespace hardline {

FractalPattern make_fractal_pattern(int width, int height) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("fractal pattern: frame size must be positive, got " + std::to_string(width) + "x" +
                                std::to_string(height));
  FractalPattern p;
  p.width = width;
  p.height = height;
  p.level.resize(size_t(width) * size_t(height));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const int l = pattern_level(x, y);
      p.level[size_t(y) * size_t(width) + size_t(x)] = uint8_t(l);
      ++p.counts[size_t(l)];
    }
  return p;
}

}  // namespace hardline
