#pragma once
// Wall time of a pipeline step, for the stats every stage reports.
#include <chrono>

namespace hardline {

inline double ms_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace hardline
