#pragma once
// Inside FrameSession (not a public header): the state a still view keeps between frames, the
// plain data one frame's stages hand each other, and the small rules they share. The stages
// are FrameSession's members, one file each: frame_plan_stage.cpp (plan the view: feature
// buffer and ray queue), frame_trace_stage.cpp (trace until the stop), frame_session.cpp
// (the frame as the list of its stages, reconstruction, display and encoding),
// frame_subsample.cpp (the paper's baseline).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "schedule/frame_session.h"

namespace hardline {

struct FrameSession::Progressive {
  FrameRequest request;  // the view this state belongs to
  FramePlan plan;
  SampleSet samples;
  size_t cursor = 0;
  bool background_queued = false;
  // Queue ranges traced at reduced quality: traced again at full quality once the queue
  // is exhausted, so a still view still converges to the full render.
  std::vector<std::pair<size_t, size_t>> reduced;
  bool kept = true;  // false: the next frame plans anew whatever its view (forget_view)
  // Sample reuse: the queue positions before this skip the reused pixels (the first pass);
  // once it is done, the reused pixels are queued again in the queue's order, so a still view
  // still converges to the full render.
  size_t first_pass_end = 0;
  bool reused_queued = false;
  // Past one sample per pixel (FrameRequest::still_spp), once every pixel is traced: the
  // sum of the passes so far (render_accumulated's, in its order), the samples each pixel
  // has (those in tiles before next_tile one more), and the pass being traced into.
  bool full = false;  // every pixel traced at full quality: the 1-sample-per-pixel image
  std::vector<double> sum;
  int spp = 1;
  int next_tile = 0;
  ImageRGBf pass;
};

// One frame's trace, from the plan to the reconstruction: its window and what it traced.
struct FrameSession::TraceRun {
  int64_t due = 0;           // the frame's deadline
  int64_t stop = 0;          // the deadline less the post-trace reserve
  int64_t t_plan = 0;        // when planning began
  int64_t t_trace = 0;       // when tracing began
  int64_t t_full = 0;        // when the full-quality tracing began (after a coarse lattice)
  int64_t planned_stop = 0;  // the stop the reserve learns from (post_start_ns in finish)
  int64_t stopped = 0;       // when the last trace call returned
  int64_t completing_ns = 0; // time spent writing the rest of a lazily written queue
  int64_t gave_way_ns = 0;   // time other frames ran inside this one's trace (FrameRequest::give_way)
  std::function<bool()> give_way;
  size_t before = 0;         // the queue cursor when the frame began
  size_t cap = SIZE_MAX;     // FrameRequest::max_rays past `before`
  size_t reduced_from = SIZE_MAX;
  int tracers = 1;
  bool refined = false;      // the frame continues its view's queue
  bool reactive = false;
  bool queue_done = false;   // the view's queue is traced to its end
  DeadlineTraceOptions options;
  std::optional<TraceContext> reduced_ctx;
};

// A running cost estimate: a fifth of each new measurement, the measurement itself at first.
inline double running_mean(double estimate, double measured) {
  return estimate > 0.0 ? 0.8 * estimate + 0.2 * measured : measured;
}

// The per-ray quality knob's AO samples: half of the session's.
inline int reduced_ao_samples(int ao_samples) { return ao_samples > 1 ? ao_samples / 2 : ao_samples; }

// Continue the previous frame's queue only for exactly the same view of the same frame.
bool same_view(const FrameRequest& a, const FrameRequest& b);
// Throws std::invalid_argument for a frame no session renders.
void validate_frame_request(const FrameRequest& r);

}  // namespace hardline
