#include "trace/surface.h"

#include <cmath>

#include <glm/geometric.hpp>

namespace hardline {

glm::vec3 sample_texture(const Texture& tex, glm::vec2 uv) {
  if (tex.width <= 0 || tex.height <= 0) return glm::vec3(1.0f);
  const float fx = (uv.x - std::floor(uv.x)) * float(tex.width) - 0.5f;
  const float fy = (uv.y - std::floor(uv.y)) * float(tex.height) - 0.5f;
  const float x0f = std::floor(fx), y0f = std::floor(fy);
  const float ax = fx - x0f, ay = fy - y0f;
  auto wrap = [](int i, int n) { i %= n; return i < 0 ? i + n : i; };
  const int x0 = wrap(int(x0f), tex.width), x1 = wrap(int(x0f) + 1, tex.width);
  const int y0 = wrap(int(y0f), tex.height), y1 = wrap(int(y0f) + 1, tex.height);
  auto at = [&](int x, int y) {
    const float* p = &tex.rgb[(size_t(y) * size_t(tex.width) + size_t(x)) * 3];
    return glm::vec3(p[0], p[1], p[2]);
  };
  return (at(x0, y0) * (1 - ax) + at(x1, y0) * ax) * (1 - ay) + (at(x0, y1) * (1 - ax) + at(x1, y1) * ax) * ay;
}

}  // namespace hardline
