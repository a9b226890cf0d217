#pragma once
// What the lines, their visibility and their splats cost a new view at each plan scale, as
// the last whole plan measured them: the plan clock's estimate of whether a view has time
// for its lines (FrameSession).
#include <cstddef>
#include <cstdint>
#include <map>

namespace hardline {

struct FeatureStageNs {
  int64_t lines = 0, visibility = 0, splats = 0;
  int64_t depth = 0;  // the depth pass the lines need; a plan without them casts coverage alone
  // Each stage's estimate times num / den (faded, so that one slow moment, the depth pass's
  // too, does not keep the lines away for good).
  void fade(int64_t num, int64_t den) {
    lines = lines * num / den;
    visibility = visibility * num / den;
    splats = splats * num / den;
    depth = depth * num / den;
  }
};

class FeatureCostBook {
 public:
  // The estimate for `scale`, to read and to update: its own last measurement, or for a
  // scale not planned at yet the nearest finer scale's (a coarser plan costs no more; the
  // warm-up frames plan at the requested scale, so a 60 fps stream's first views at 1/8
  // would otherwise count its lines as free). Zero where no finer scale is known either.
  FeatureStageNs& at(int scale);
  // The same estimate, read only.
  FeatureStageNs estimate(int scale) const;
  // Every estimate times `factor` (the same scene at a frame `factor` times as large).
  FeatureCostBook scaled(double factor) const;

 private:
  std::map<int, FeatureStageNs> by_scale_;
};

// Whether a new view's lines are worth their time. They only order the rays past the base
// lattice (which goes first either way), so they are not when their cost `lines_ns` is
// more than `share_max` of the time left to the stop past the lattice (`base_rays` at
// `ns_per_ray`). Always worth it with share_max <= 0, no cost per ray known yet, or no
// cost of the lines known yet (they must run once to be weighed).
bool lines_worth_their_time(int64_t lines_ns, int64_t to_stop_ns, size_t base_rays, double ns_per_ray,
                            double share_max);

}  // namespace hardline
