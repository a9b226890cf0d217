#pragma once
// Which feature-buffer scale a new view plans at (FrameSession), from what planning at each
// scale last cost: the finest from the request's down to kCoarsestPlanScale whose plan stays
// under kPlanShareFine of the deadline (reached one measured scale a view), and never one
// over kPlanShareMax while a coarser one is left. A scale not planned at yet is reckoned from the nearest one that was (half
// the pixels a side, half the time); a measured one is believed over that guess, because
// the guess can be far off: a CT volume's 1/4 plan took 8 ms against 2.3 ms at 1/8, not 4.6.
#include <cstdint>
#include <map>
#include <utility>

namespace hardline {

// The coarsest feature buffer a session plans at when planning would eat its deadline
// (1/8 of the frame a side): what admission reckons a frame at the minimum quality with.
constexpr int kCoarsestPlanScale = 8;
constexpr double kPlanShareMax = 0.35;   // of the deadline: over this, plan coarser
constexpr double kPlanShareFine = 0.12;  // under this, a finer scale is worth its time

class PlanScaleBook {
 public:
  PlanScaleBook() = default;
  // A book that already holds these plan times (ns, by scale), unfaded.
  explicit PlanScaleBook(std::map<int, double> ns) : ns_(std::move(ns)) {}
  // A whole plan at `scale` took `ns`. The other scales' costs fade by kFade, so that one
  // slow moment does not keep a scale away for good (it is tried again after ~30 views).
  void record(int scale, int64_t ns);
  // The expected plan time at `scale`; 0 before any plan was measured.
  double estimate(int scale) const;
  bool empty() const { return ns_.empty(); }
  bool measured(int scale) const { return ns_.count(scale) > 0; }  // else estimate() guesses

  static constexpr double kFade = 0.99;

 private:
  std::map<int, double> ns_;
};

// The scale for a new view: from `start` (the last view's, or the request's), at least
// `requested`, for a deadline of `deadline_ns`.
int choose_plan_scale(const PlanScaleBook& book, int start, int requested, double deadline_ns);

}  // namespace hardline
