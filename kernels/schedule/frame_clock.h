#pragma once
// The clock every deadline decision reads. Injectable, so tests drive time by hand and
// assert behaviour without ever timing anything.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>

namespace hardline {

// Nanoseconds on a monotonic clock.
using Clock = std::function<int64_t()>;

inline int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
inline Clock steady_clock_source() { return steady_now_ns; }

constexpr int64_t kNsPerMs = 1'000'000;
inline double ns_to_ms(int64_t ns) { return double(ns) / 1e6; }
inline int64_t ms_to_ns(double ms) { return int64_t(ms * 1e6); }

// A clock for tests: time moves only when the test (or a hook) advances it.
class ManualClock {
 public:
  int64_t now() const { return t_.load(); }
  void advance(int64_t ns) { t_ += ns; }
  void set(int64_t ns) { t_ = ns; }
  Clock source() {
    return [this] { return now(); };
  }

 private:
  std::atomic<int64_t> t_{0};
};

}  // namespace hardline
