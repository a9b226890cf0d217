#pragma once
// What a FrameSession has learnt of its frames' costs, as plain data (docs/design.md "Deadline
// accounting"): a new session of the same scene, size and look starts from it, so that its
// first frame, a still's included, is planned and budgeted as the last one was instead of
// from defaults (the plan at the finest scale, the whole queue written, an 8 ms reserve).
#include <array>
#include <cstddef>
#include <cstdint>
#include <utility>

#include "image/encode.h"
#include "schedule/feature_cost_book.h"
#include "schedule/plan_scale_book.h"
#include "schedule/post_trace_reserve.h"

namespace hardline {

// How fast the least frame's post-trace figure forgets a slow frame (per frame): about the
// slowest of the last hundred.
constexpr double kPostHighDecay = 0.99;

// Frames are encoded as JPEG or PNG (EXR is for files); each has its own post-trace cost.
constexpr size_t kFrameEncodings = 2;
inline size_t encoding_index(ImageFormat f) { return f == ImageFormat::Png ? 1 : 0; }

struct FrameCosts {
  PlanScaleBook plan;               // a whole plan, by feature-buffer scale
  int plan_scale = 0;               // the scale the last new view planned at (0: none yet)
  FeatureCostBook features;         // the lines, their visibility, splats and depth pass, by scale
  double ns_per_pixel = 0.0;        // a full-quality traced pixel, all tracers together (0: unknown)
  double coarse_ns_per_pixel = 0.0; // a base-lattice pixel in the coarse look (0: unknown)
  int64_t queue_ns = 0;             // the last new view's queue and samples
  size_t base_rays = 0;             // the last new view's base lattice ...
  std::pair<int, int> base_size{0, 0};  // ... at this frame size
  int64_t claim_ns = 0;             // one worker's last claim at the stop
  // Reconstruction, display and encoding after the stop, by encoding_index(): PNG costs
  // several times what JPEG does at the same size.
  std::array<PostTraceReserve, kFrameEncodings> post_trace;
  // Whether each post_trace entry was measured (calibrated or learnt), not a default.
  std::array<bool, kFrameEncodings> post_trace_measured{};
  // The post-trace stages' own time (reconstruction, display, encoding) in the recent slow
  // frames, by encoding_index(): each frame's time or the last figure decayed by
  // kPostHighDecay, whichever is more. The least frame's share: free of a stopped trace's
  // overrun, but not of the slow moments a still admitted on it must survive. 0: not measured.
  std::array<double, kFrameEncodings> post_stages_ns{};
};

// `costs` learnt at one frame size, as a first guess for another `pixel_ratio` times as
// large: what scales with the pixels (plans, the queue, the lattice, the post-trace bound)
// scales, what is per pixel stays. Each post-trace reserve restarts from its scaled bound
// with the margins of a reserve nothing has measured yet.
FrameCosts scale_costs(const FrameCosts& costs, double pixel_ratio, double reserve_margin, int64_t min_margin_ns);

}  // namespace hardline
