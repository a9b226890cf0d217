#include "schedule/frame_costs.h"

#include <cmath>

namespace hardline {

FrameCosts scale_costs(const FrameCosts& costs, double pixel_ratio, double reserve_margin, int64_t min_margin_ns) {
  FrameCosts c = costs;
  auto scaled = [&](double ns) { return ns * pixel_ratio; };
  std::map<int, double> plans;
  for (const int scale : {1, 2, 4, 8, 16})
    if (costs.plan.measured(scale)) plans[scale] = scaled(costs.plan.estimate(scale));
  c.plan = PlanScaleBook(plans);
  c.features = costs.features.scaled(pixel_ratio);
  c.queue_ns = int64_t(scaled(double(costs.queue_ns)));
  c.base_rays = size_t(std::llround(scaled(double(costs.base_rays))));
  c.base_size = {0, 0};  // not this size's lattice
  for (double& ns : c.post_stages_ns) ns = scaled(ns);
  for (size_t e = 0; e < kFrameEncodings; ++e)
    if (costs.post_trace_measured[e])
      c.post_trace[e] = PostTraceReserve(int64_t(scaled(double(costs.post_trace[e].bound_ns()))), reserve_margin,
                                         min_margin_ns);
  return c;
}

}  // namespace hardline
