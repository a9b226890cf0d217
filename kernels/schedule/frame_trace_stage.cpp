// Trace until the stop (paper §5): the queue in priority order on all cores, the base lattice in
// the coarse look when there is no time for it at full quality, the rays past it at reduced
// quality when a new view is short of time; then what this frame's rays teach the costs.
#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include <tbb/task_arena.h>

#include "schedule/frame_stages.h"

namespace hardline {

// Once the queue is exhausted: first what the feature buffer called background (so the
// converged frame is the full render even where the buffer's coarser coverage was wrong),
// then the pixels traced at reduced quality, again at full quality. True: something queued.
bool FrameSession::queue_the_rest(bool reactive) {
  Progressive& s = *state_;
  if (reactive || s.cursor != s.plan.order.size()) return false;
  if (!s.background_queued) {
    s.background_queued = true;
    const size_t n = s.plan.order.size();
    for (uint32_t px = 0; px < uint32_t(s.samples.state.size()); ++px)
      if (s.samples.state[px] == SampleState::Background) s.plan.order.push_back(px);
    if (s.plan.order.size() > n) return true;
  }
  if (!s.reduced.empty()) {
    std::vector<uint32_t> again;
    for (const auto& [a, b] : s.reduced) again.insert(again.end(), s.plan.order.begin() + a, s.plan.order.begin() + b);
    s.plan.order.insert(s.plan.order.end(), again.begin(), again.end());
    s.reduced.clear();
    return true;
  }
  if (s.reused_queued || s.samples.reused.empty()) return false;
  s.reused_queued = true;  // the samples shown from earlier views, traced for this one, in the queue's order
  std::vector<uint32_t> reused;
  for (size_t i = 0; i < s.first_pass_end; ++i)
    if (s.samples.reused[s.plan.order[i]]) reused.push_back(s.plan.order[i]);
  s.plan.order.insert(s.plan.order.end(), reused.begin(), reused.end());
  return !reused.empty();
}

void FrameSession::begin_trace(const FrameRequest& req, TraceRun& run, FrameStats& st) {
  Progressive& s = *state_;
  queue_the_rest(run.reactive);
  st.budget_ms = std::max(0.0, ns_to_ms(run.stop - clock_()));
  run.before = s.cursor;
  run.t_trace = clock_();
  // A stop already past when tracing began (the plan ran over) counts from then: the plan's
  // overrun is not post-trace work, and counting it would feed back into an ever larger reserve.
  run.planned_stop = std::max(run.stop, run.t_trace);
  run.t_full = run.t_trace;
  run.stopped = run.t_trace;
  run.cap = req.max_rays ? run.before + req.max_rays : SIZE_MAX;
  run.options = options_.trace;
  run.options.yield_ns = req.yield_ns;
  run.options.crew = req.crew;
  run.give_way = req.give_way;
  run.options.keep_alive = scene_;
  if (!s.samples.reused.empty()) {  // the first pass leaves out what earlier views showed
    run.options.skip = s.samples.reused.data();
    run.options.skip_before = s.first_pass_end;
  }
  // Claims that end at the stop, by one worker's time per ray: the frames' recent cost per
  // pixel with all workers tracing, times their number.
  run.tracers = req.crew && req.crew->helpers() > 0 ? req.crew->helpers()
                : options_.trace.workers > 0       ? options_.trace.workers
                                                   : tbb::this_task_arena::max_concurrency();
  run.options.worker_ns_per_ray = costs_.ns_per_pixel * double(run.tracers);
  st.base_rays = s.plan.bucket_begin.size() > 1 ? s.plan.bucket_begin[1] : 0;
  if (!run.refined && !run.reactive) {
    costs_.base_rays = st.base_rays;
    costs_.base_size = {req.width, req.height};
  }
}

// Too little time for the base lattice at full quality: trace it with the cheap look first
// (primary + Lambert + shadow), so the frame is coarse rather than empty. The cursor does
// not move for these, so later frames of the view trace them again at full quality. A
// quarter of the lattice (spread over the frame: the queue's order is random) goes out
// whatever the clock says, so no frame is empty; the rest stops at the clock, and when the
// plan ran late it may eat into the reserve's margin, never into the bound itself: a
// lattice cut short reconstructs from the part that was traced.
void FrameSession::trace_base_lattice_coarse(const FrameRequest& req, TraceRun& run, FrameStats& st) {
  Progressive& s = *state_;
  const size_t base = std::min(run.cap, st.base_rays);
  if (run.reactive || s.cursor != 0 ||
      !base_lattice_needs_coarse_look(double(run.stop - run.t_trace), base, costs_.ns_per_pixel))
    return;
  TraceContext cheap(*scene_, req.camera, coarse_shading_, req.width, req.height);
  cheap.reusable_look = false;  // traced again at full quality before it may be reused
  DeadlineTraceOptions coarse_options = run.options;
  coarse_options.reduced = nullptr;
  coarse_options.worker_ns_per_ray = 0.0;  // the cheap look costs a fraction of a full pixel: whole chunks
  coarse_options.yield_ns = nullptr;  // the least a frame sends is not given up for another frame
  const size_t least = least_lattice(base);
  const DeadlineTraceResult first = trace_until(cheap, s.plan.order.data(), 0, least, s.samples, clock_,
                                                std::numeric_limits<int64_t>::max(), coarse_options);
  coarse_options.yield_ns = run.options.yield_ns;
  const int64_t coarse_stop =
      options_.lattice_into_margin ? std::max(run.stop, run.due - reserve_of(req).bound_ns()) : run.stop;
  const DeadlineTraceResult rest = trace_until(cheap, s.plan.order.data(), least, base, s.samples, clock_,
                                               coarse_stop, coarse_options);
  st.rays += first.rays;
  st.rays += rest.rays;
  st.coarse_base = true;
  // Past the stop on purpose: the reserve must learn from the coarse pass's own stop, or
  // the pass's time feeds a larger reserve, which makes the next frames coarse too.
  if (rest.stopped_ns > run.stop) run.planned_stop = std::max(run.planned_stop, coarse_stop);
  run.t_full = clock_();
  if (rest.end > 0) {  // what the least frame's lattice costs (least_frame_ns)
    const double ns = double(run.t_full - run.t_trace) / double(rest.end);
    costs_.coarse_ns_per_pixel = running_mean(costs_.coarse_ns_per_pixel, ns);
  }
}

// The quality knob: only while a view is new (a still view's passes are all full quality),
// from a chunk boundary so that exactly [reduced_from, end) is known to be reduced.
void FrameSession::pick_reduced_quality(const FrameRequest& req, TraceRun& run, const FrameStats& st) {
  const Progressive& s = *state_;
  size_t reduced_bucket = size_t(std::max(0, req.reduced_quality_bucket));
  if (req.reduced_quality_bucket == 0 && !scene_->data().volume &&
      view_short_of_time(double(run.stop - run.t_full), st.base_rays, costs_.ns_per_pixel, options_.reduce_below_lattices))
    reduced_bucket = 1;  // every ray past the lattice at reduced quality
  if (has_reduced_ && !run.refined && !run.reactive && reduced_bucket > 0 && reduced_bucket < s.plan.bucket_begin.size()) {
    run.reduced_ctx.emplace(*scene_, req.camera, reduced_shading(), req.width, req.height);
    const size_t chunk = std::max<size_t>(1, run.options.chunk);
    const size_t from = std::max<size_t>(s.plan.bucket_begin[reduced_bucket], s.cursor);
    run.reduced_from = s.cursor + (from - s.cursor + chunk - 1) / chunk * chunk;
    run.options.reduced = &*run.reduced_ctx;
    run.options.reduced_from = run.reduced_from;
  }
}

// Trace until the budget; a queue exhausted with time to spare goes on with the rest
// (background, then reduced pixels at full quality) in the same frame. A frame that
// reaches the unwritten part of the queue writes it first (its time is not the pixels').
void FrameSession::trace_until_stop(const TraceContext& ctx, TraceRun& run, FrameStats& st) {
  Progressive& s = *state_;
  for (;;) {
    if (s.cursor >= s.plan.queue_filled) {
      const int64_t t = clock_();
      complete_queue(s.plan, &queue_scratch_);
      run.completing_ns += clock_() - t;
      st.queue_completed = true;
    }
    const size_t end = std::min({s.plan.order.size(), run.cap, s.plan.queue_filled});
    const DeadlineTraceResult traced =
        trace_until(ctx, s.plan.order.data(), s.cursor, end, s.samples, clock_, run.stop, run.options);
    if (run.options.reduced && traced.end > run.reduced_from) {
      s.reduced.emplace_back(run.reduced_from, traced.end);
      st.reduced_rays += traced.end - run.reduced_from;
    }
    s.cursor = traced.end;
    // Dropped chunks go to the end of the queue: the view is not done until they are traced.
    for (const auto& [a, b] : traced.abandoned) {
      const std::vector<uint32_t> again(s.plan.order.begin() + std::ptrdiff_t(a), s.plan.order.begin() + std::ptrdiff_t(b));
      s.plan.order.insert(s.plan.order.end(), again.begin(), again.end());
      st.abandoned_rays += b - a;
    }
    st.rays += traced.rays;
    run.stopped = traced.stopped_ns;
    run.options.reduced = nullptr;  // what follows is full quality
    if (s.cursor >= run.cap || clock_() >= run.stop) break;
    if (s.cursor < end) {  // stopped short of its stop: at the yield, or a claim would not fit
      if (!run.give_way) break;
      const int64_t t = clock_();
      const bool ran = run.give_way();
      run.gave_way_ns += clock_() - t;
      if (!ran || clock_() >= run.stop) break;
      continue;
    }
    const bool at_unwritten = s.cursor >= s.plan.queue_filled;
    if (!(at_unwritten || queue_the_rest(run.reactive))) break;
  }
}

void FrameSession::learn_trace_costs(const FrameRequest& req, TraceRun& run, FrameStats& st) {
  const Progressive& s = *state_;
  st.trace_ms = ns_to_ms(run.stopped - run.t_trace - run.gave_way_ns);
  if (s.cursor > run.before) {  // the cost of a full-quality pixel, for the test above
    // Not counting the coarse pass: its time over the few full pixels after it made the
    // next views coarse too (the dragon at 60 fps went coarse in 58 frames of 60). Reduced
    // pixels count at their share of a full one's rays.
    const double full_pixels =
        double(s.cursor - run.before - st.reduced_rays) + double(st.reduced_rays) * reduced_cost_share_;
    const double ns =
        double(run.stopped - run.t_full - run.completing_ns - run.gave_way_ns) / std::max(1.0, full_pixels);
    costs_.ns_per_pixel = running_mean(costs_.ns_per_pixel, ns);
  }
  {  // one worker's last claim at the stop, for the reserve of a frame that ends before it
    const double worker_ns = run.options.worker_ns_per_ray > 0.0 ? run.options.worker_ns_per_ray
                                                                 : costs_.ns_per_pixel * double(run.tracers);
    costs_.claim_ns = int64_t(worker_ns * double(claim_size(run.options, 0)));
  }
  const double frame_pixels = double(req.width) * double(req.height);
  st.rays_this_frame = s.cursor - run.before - st.abandoned_rays;
  st.reused_pixels = s.samples.reused_count();
  st.pixels_traced = s.samples.traced_count() - st.reused_pixels;
  st.traced_fraction = double(st.pixels_traced) / frame_pixels;
  run.queue_done = s.cursor == s.plan.order.size();
  state_->full = st.pixels_traced == size_t(frame_pixels) && s.reduced.empty() && run.queue_done;
  st.converged = state_->full && req.still_spp <= 1;
  if (!s.plan.bucket_begin.empty()) {
    int b = 0;
    while (b + 1 < int(s.plan.bucket_begin.size()) && s.plan.bucket_begin[size_t(b) + 1] <= s.cursor) ++b;
    st.buckets_done = b;
  }
}

}  // namespace hardline
