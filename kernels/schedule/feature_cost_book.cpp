#include "schedule/feature_cost_book.h"

#include <iterator>

namespace hardline {

FeatureStageNs& FeatureCostBook::at(int scale) {
  const auto [it, fresh] = by_scale_.try_emplace(scale);
  if (fresh && it != by_scale_.begin()) it->second = std::prev(it)->second;
  return it->second;
}

FeatureStageNs FeatureCostBook::estimate(int scale) const {
  auto it = by_scale_.lower_bound(scale);
  if (it != by_scale_.end() && it->first == scale) return it->second;
  return it == by_scale_.begin() ? FeatureStageNs{} : std::prev(it)->second;
}

FeatureCostBook FeatureCostBook::scaled(double factor) const {
  FeatureCostBook out;
  auto times = [factor](int64_t ns) { return int64_t(double(ns) * factor); };
  for (const auto& [scale, f] : by_scale_)
    out.by_scale_[scale] = {times(f.lines), times(f.visibility), times(f.splats), times(f.depth)};
  return out;
}

bool lines_worth_their_time(int64_t lines_ns, int64_t to_stop_ns, size_t base_rays, double ns_per_ray,
                            double share_max) {
  if (!(share_max > 0.0) || !(ns_per_ray > 0.0) || lines_ns <= 0) return true;
  const double past_lattice = double(to_stop_ns) - double(base_rays) * ns_per_ray;
  return double(lines_ns) <= share_max * past_lattice;
}

}  // namespace hardline
