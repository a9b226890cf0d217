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
  // `initial_ns`: the start-up calibration. The bound is the second largest of the last
  // kWindow measurements (the largest while there is one; the calibration until there is
  // any), taken outside the worst one's hiccup: its neighbours, and the run of frames around
  // it above kHiccup times the median, since a slow patch of the machine spans many frames.
  // The reserve is the bound plus `margin` times the window's median, or `min_margin_ns`
  // where that is more (at least kStartMargin times the median for the first kSettled
  // frames). The margin is a share of the median, not of the bound: on a VM whose slow
  // frames take twice the median, a margin on the bound would double the hiccup itself,
  // which the bound already covers. The floor is absolute time since a hiccup is (a
  // descheduled thread costs milliseconds however small the frame).
  explicit PostTraceReserve(int64_t initial_ns = 5'000'000, double margin = 0.5, int64_t min_margin_ns = 0);

  int64_t reserve_ns() const { return reserve_ns_; }
  // The same bound without the margin: what the post-trace work itself takes at the 99.9th
  // percentile. A frame that has run out of time may eat into the margin, never past this.
  int64_t bound_ns() const { return bound_ns_; }
  void record(int64_t measured_ns);
  // The same measurements under another session's margins (a seed taken over).
  void set_margins(double margin, int64_t min_margin_ns);
  size_t samples() const { return count_; }

  // The second worst of 1024 is the 99.9th percentile, the share of frames that must be on
  // time; 34 s at 30 fps. (128 frames, the 99.2nd, left 2-3 late frames per 1000 on a 2-core
  // VM, from 3 ms hiccups in reconstruction or display.)
  static constexpr size_t kWindow = 1024;
  // Until this many frames are in, the bound is an estimate from a handful and the first
  // frames after a warm-up run colder: the margin is at least kStartMargin of the median.
  // Of the median, not of the bound, for the reason above: a hiccup among the first frames
  // is in the bound already, and 1.75 x that bound took a third of the trace time from the
  // rest of a 30 fps volume stream's first second.
  static constexpr size_t kSettled = 32;
  static constexpr double kStartMargin = 0.75;
  static constexpr double kHiccup = 1.5;

 private:
  std::array<int64_t, kWindow> recent_{};
  size_t count_ = 0;
  size_t next_ = 0;
  int64_t initial_ns_;
  double margin_;  // a share of the median
  int64_t min_margin_ns_;
  int64_t reserve_ns_;  // recomputed by record(), read several times per frame
  int64_t bound_ns_;

  struct Spread {
    int64_t bound;   // the second worst outside the worst's hiccup
    int64_t median;
  };
  Spread compute_spread() const;
  void update();
};

}  // namespace hardline
