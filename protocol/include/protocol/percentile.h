#pragma once
// The one percentile every figure hardline reports is computed with: the server's `stats`
// message, the load and stills harnesses, the benchmarks. Linear interpolation between the
// two closest ranks (numpy's default): q = 0 is the least value, q = 1 the largest, q = 0.5
// of an even count the mean of the middle two. 0 for no values.
#include <algorithm>
#include <cstddef>
#include <vector>

namespace hardline::protocol {

inline double percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double rank = std::clamp(q, 0.0, 1.0) * double(values.size() - 1);
  const size_t lo = size_t(rank), hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (values[hi] - values[lo]) * (rank - double(lo));
}

}  // namespace hardline::protocol
