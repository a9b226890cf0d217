#pragma once
// What the lines, their visibility and their splats cost a new view at each plan scale, as
// the last whole plan measured them: the plan clock's estimate of whether a view has time
// for its lines (FrameSession).
#include <cstdint>
#include <map>

namespace hardline {

struct FeatureStageNs {
  int64_t lines = 0, visibility = 0, splats = 0;
};

class FeatureCostBook {
 public:
  // The estimate for `scale`, to read and to update: its own last measurement, or for a
  // scale not planned at yet the nearest finer scale's (a coarser plan costs no more; the
  // warm-up frames plan at the requested scale, so a 60 fps stream's first views at 1/8
  // would otherwise count its lines as free). Zero where no finer scale is known either.
  FeatureStageNs& at(int scale);

 private:
  std::map<int, FeatureStageNs> by_scale_;
};

}  // namespace hardline
