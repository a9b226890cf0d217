#include "sampling/priority.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <vector>

namespace hardline {

void PriorityMap::range(float& lo, float& hi) const {
  lo = hi = (*this)(0.0f, 0.0f);
  constexpr int n = 32;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      const float v = (*this)(float(i) / n, float(j) / n);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
}

PriorityMap parse_alpha(const std::string& text) {
  std::vector<float> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const float f = std::strtof(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(f))
      throw std::invalid_argument("--alpha: '" + item + "' is not a finite number");
    v.push_back(f);
  }
  if (v.size() != 6)
    throw std::invalid_argument("--alpha expects six numbers a00,a10,a01,a11,a20,a02, got " + std::to_string(v.size()));
  return PriorityMap{v[0], v[1], v[2], v[3], v[4], v[5]};
}

}  // namespace hardline
