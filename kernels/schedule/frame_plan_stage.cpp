// Plan the view (paper §4): the feature buffer from the lines, and the ray queue ordered by
// priority into buckets, once per view; a still view's later frames continue its queue.
#include <algorithm>
#include <cstdint>

#include "schedule/frame_stages.h"

namespace hardline {

void FrameSession::plan_view(const FrameRequest& req, const TraceContext& ctx, TraceRun& run, FrameStats& st) {
  run.refined = state_ && state_->kept && same_view(state_->request, req);
  const int64_t t_plan = run.t_plan = clock_();
  run.reactive = req.control == ControlMode::Reactive;
  if (!run.refined || run.reactive) plan_new_view(req, ctx, run, st);
  st.refined = run.refined;
  st.featurebuf_scale = state_->plan.featurebuf.scale;
  st.plan_ms = ns_to_ms(clock_() - t_plan);
  if (!run.refined && !st.features_skipped) {  // a plan cut short says nothing of what a whole one costs
    last_plan_ns_ = std::max<int64_t>(1, clock_() - t_plan);
    const int scale = state_->plan.featurebuf.scale;
    if (!cold_seeded_plan(scale)) costs_.plan.record(scale, last_plan_ns_);
  } else if (!run.refined) {
    // A plan cut short costs at least what it took: a book that guesses less would send the
    // next views back to this scale, over and over (a CT volume's depth pass at 1/2).
    const int scale = state_->plan.featurebuf.scale;
    const int64_t took = clock_() - t_plan;
    if (!cold_seeded_plan(scale) && double(took) > costs_.plan.estimate(scale)) costs_.plan.record(scale, took);
  }
}

bool FrameSession::reuses(const FrameRequest& req) const {
  return options_.reuse_samples && !scene_->data().volume && req.control == ControlMode::HardDeadline &&
         size_t(req.width) * size_t(req.height) <= options_.reuse_max_pixels;
}

AdaptiveSettings FrameSession::view_settings(const FrameRequest& req, const TraceRun& run) {
  const bool reactive = run.reactive;
  AdaptiveSettings settings = req.settings;
  settings.mode = req.mode;
  settings.keep_depth = reuses(req);
  if (reactive) {
    if (!reactive_a00_) reactive_a00_ = req.settings.alpha.a00;
    settings.threshold = -*reactive_a00_;
  }
  if (options_.plan_scale_follows_deadline) {  // the plan's resolution follows the deadline
    // What is left of it: a frame that waited behind others, or must yield to one, cannot
    // take the plan its whole deadline would afford.
    int64_t end = run.due;
    if (req.yield_ns) end = std::min(end, req.yield_ns->load(std::memory_order_relaxed));
    const double left_ns = std::min(double(ms_to_ns(req.deadline_ms)), double(std::max<int64_t>(0, end - run.t_plan)));
    const int scale = choose_plan_scale(costs_.plan, costs_.plan_scale, settings.featurebuf.scale, left_ns);
    costs_.plan_scale = scale;
    settings.featurebuf.scale = scale;
  }
  return settings;
}

void FrameSession::plan_new_view(const FrameRequest& req, const TraceContext& ctx, const TraceRun& run, FrameStats& st) {
  auto p = std::make_shared<Progressive>();
  p->request = req;
  const AdaptiveSettings settings = view_settings(req, run);
  // The lines, their visibility and their splats only refine the order: when, by the last
  // whole plan's times at this scale, they and the queue after them would end past the
  // trace's stop (a slow machine this frame, or a deadline too short for them), the view
  // goes without. Each view that goes without lowers that estimate by a tenth, so that a
  // slow moment does not keep the lines away for good. (Going without whenever they would
  // take half the time to the stop cost SSIM at 45 fps: that time includes the lattice.)
  // They also go when they would take more than SessionOptions::lines_share_max of the
  // time the frame has past its base lattice, the only rays whose order they decide; that
  // estimate fades by 2 % a view, so the lines are weighed again now and then.
  const int64_t plan_stop = run.stop - costs_.queue_ns;
  FeatureStageNs& cost = costs_.features.at(settings.featurebuf.scale);
  // Background pixels join the queue only once it is exhausted (a still camera
  // converging): a moving camera never pays for ordering them. Only the part of the queue
  // this frame could trace four times over is written now (by the last views' cost per
  // pixel; all of it before one is known), the rest when a frame gets there.
  const double to_stop_ns = double(run.stop - clock_());
  const size_t eager = run.reactive || !(costs_.ns_per_pixel > 0.0)
                           ? SIZE_MAX
                           : size_t(4.0 * std::max(0.0, to_stop_ns) / costs_.ns_per_pixel) + 1;
  bool not_worth = false;
  // Asked before the depth pass too (PlanStage::Coverage), with its last time counted: a
  // view that goes without from the start casts coverage alone, for less.
  p->plan = plan_frame(ctx, req.camera, cache_.get(), settings, false, &queue_scratch_, [&](PlanStage next) {
    const int64_t depth = next == PlanStage::Coverage ? cost.depth : 0;
    const int64_t lines = next != PlanStage::Visibility ? cost.lines : 0;
    const int64_t rest = lines + cost.visibility + cost.splats;
    const int64_t now = clock_();
    if (now + depth + rest > plan_stop) return true;
    if (next == PlanStage::Visibility || run.reactive) return false;
    const size_t base = costs_.base_size == std::pair{req.width, req.height} ? costs_.base_rays : 0;
    not_worth = !lines_worth_their_time(rest, plan_stop - now - depth, base, costs_.ns_per_pixel, options_.lines_share_max);
    return not_worth;
  }, eager);
  learn_feature_costs(p->plan, cost, not_worth, st);
  if (run.refined) {  // reactive, still view: keep every sample, trace only what the new threshold adds
    p->samples = std::move(state_->samples);
    std::erase_if(p->plan.order, [&](uint32_t px) { return p->samples.state[px] == SampleState::Traced; });
    p->plan.bucket_begin.clear();
  } else {
    const int64_t t_samples = clock_();
    if (state_) {  // reuse the last view's buffers: no new pages to fault in every frame
      p->samples = std::move(state_->samples);
    }
    const bool reuse = reuses(req);
    if (reuse) reuse_.keep_last_view(p->samples);
    reset_samples(p->samples, p->plan, ctx);
    st.samples_ms = ns_to_ms(clock_() - t_samples);
    if (reuse) {
      const int64_t t_reuse = clock_();
      st.reuse = reuse_.reproject(ctx, p->plan.depth, p->plan.featurebuf.scale, p->samples, options_.reuse);
      p->first_pass_end = p->plan.order.size();
      st.reuse_ms = ns_to_ms(clock_() - t_reuse);
    } else {
      reuse_.clear();
      p->samples.surfaces = {};
      p->samples.reused = {};
    }
  }
  costs_.queue_ns = ms_to_ns(p->plan.queue_ms + st.samples_ms + st.reuse_ms);
  st.depth_ms = p->plan.depth_ms;
  st.lines_ms = p->plan.lines_ms;
  st.visibility_ms = p->plan.visibility_ms;
  st.featurebuf_ms = p->plan.featurebuf_ms;
  st.queue_ms = p->plan.queue_ms;
  state_ = std::move(p);
}

void FrameSession::learn_feature_costs(const FramePlan& plan, FeatureStageNs& cost, bool not_worth, FrameStats& st) {
  if (!plan.coverage_only && !scene_->data().volume) cost.depth = ms_to_ns(plan.depth_ms);
  st.features_skipped = plan.features_skipped;
  st.lines_not_worth = not_worth;
  st.coverage_only = plan.coverage_only;
  if (not_worth) {  // weighed again once the estimate has faded; the plan's scale stays
    cost.fade(98, 100);
  } else if (plan.features_skipped) {
    cost.fade(9, 10);
    // No time for the lines at this scale: the next view tries them at a coarser one.
    if (options_.plan_scale_follows_deadline && costs_.plan_scale < kCoarsestPlanScale) costs_.plan_scale *= 2;
  } else if (plan.visible_segments > 0) {
    cost = {ms_to_ns(plan.lines_ms), ms_to_ns(plan.visibility_ms), ms_to_ns(plan.featurebuf_ms), cost.depth};
  }
}

}  // namespace hardline
