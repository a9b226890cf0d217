#pragma once
// The time a frame needs after tracing stops (reconstruction, display transform, encoding):
// a calibrated upper bound, measured at start-up and kept current from recent frames, so
// the trace budget leaves exactly enough room for it (paper §5).
#include <array>
#include <cstddef>
#include <cstdint>

namespace hardline {

class PostTraceReserve {
 public:
  // `initial_ns`: the start-up calibration. The reserve is the second largest of the last
  // kWindow measurements (the largest while there is one; the calibration until there is
  // any), times `margin`.
  explicit PostTraceReserve(int64_t initial_ns = 5'000'000, double margin = 1.25);

  int64_t reserve_ns() const;
  void record(int64_t measured_ns);
  size_t samples() const { return count_; }

  // Four seconds at 30 fps: one descheduled frame in a few hundred must stay in view long
  // enough that the next one is covered too.
  static constexpr size_t kWindow = 128;

 private:
  std::array<int64_t, kWindow> recent_{};
  size_t count_ = 0;
  size_t next_ = 0;
  int64_t initial_ns_;
  double margin_;
};

}  // namespace hardline
