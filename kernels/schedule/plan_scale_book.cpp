#include "schedule/plan_scale_book.h"

#include <algorithm>
#include <cmath>

namespace hardline {

void PlanScaleBook::record(int scale, int64_t ns) {
  for (auto& [s, v] : ns_)
    if (s != scale) v *= kFade;
  ns_[scale] = double(std::max<int64_t>(1, ns));
}

double PlanScaleBook::estimate(int scale) const {
  if (ns_.empty() || scale < 1) return 0.0;
  if (const auto it = ns_.find(scale); it != ns_.end()) return it->second;
  // The nearest measured scale (by ratio), its time scaled by the ratio of the scales.
  auto best = ns_.begin();
  for (auto it = ns_.begin(); it != ns_.end(); ++it)
    if (std::abs(std::log(double(it->first) / scale)) < std::abs(std::log(double(best->first) / scale))) best = it;
  return best->second * double(best->first) / double(scale);
}

int choose_plan_scale(const PlanScaleBook& book, int start, int requested, double deadline_ns) {
  int scale = std::max(start, requested);
  if (book.empty()) return scale;
  const double max_ns = kPlanShareMax * deadline_ns, fine_ns = kPlanShareFine * deadline_ns;
  while (book.estimate(scale) > max_ns && scale < kCoarsestPlanScale) scale *= 2;
  // Finer only from a scale under the fine share (a finer one costs more), and past a scale
  // measured before only one view at a time: a faded cost is a retry, and two faded at once
  // sent a 640x480 bunny at 30 fps from 1/8 (2 ms) straight to 1/2 (9 ms, 28 %).
  while (scale / 2 >= requested && book.estimate(scale) < fine_ns && book.estimate(scale / 2) < fine_ns) {
    scale /= 2;
    if (book.measured(scale)) break;
  }
  // A scale over the fine share gives way to a coarser one under it.
  while (scale < kCoarsestPlanScale && book.estimate(scale) > fine_ns && book.estimate(scale * 2) < fine_ns) scale *= 2;
  return scale;
}

}  // namespace hardline
