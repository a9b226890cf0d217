#include "schedule/frame_session.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <tbb/task_arena.h>

#include "reconstruct/subsample.h"
#include "trace/render_full.h"
#include "trace/trace_pixels.h"
#include "trace/volume_render.h"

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
};

namespace {

// A running cost estimate: a fifth of each new measurement, the measurement itself at first.
double running_mean(double estimate, double measured) {
  return estimate > 0.0 ? 0.8 * estimate + 0.2 * measured : measured;
}

bool same_camera(const Camera& a, const Camera& b) {
  return a.eye == b.eye && a.target == b.target && a.up == b.up && a.vfov_deg == b.vfov_deg;
}

bool same_settings(const AdaptiveSettings& a, const AdaptiveSettings& b) {
  const PriorityMap &x = a.alpha, &y = b.alpha;
  return x.a00 == y.a00 && x.a10 == y.a10 && x.a01 == y.a01 && x.a11 == y.a11 && x.a20 == y.a20 && x.a02 == y.a02 &&
         a.features.p == b.features.p && a.featurebuf.scale == b.featurebuf.scale &&
         a.featurebuf.falloff_px == b.featurebuf.falloff_px &&
         a.featurebuf.coverage_dilation == b.featurebuf.coverage_dilation && a.seed == b.seed &&
         a.threshold == b.threshold;
}

// The per-ray quality knob's AO samples: half of the session's.
int reduced_ao_samples(int ao_samples) { return ao_samples > 1 ? ao_samples / 2 : ao_samples; }

// The rays a covered mesh pixel casts: its primary ray, the shadow ray, the AO rays.
double covered_pixel_rays(bool shadows, int ao_samples) { return 1.0 + (shadows ? 1.0 : 0.0) + double(ao_samples); }

// Continue the previous frame's queue only for exactly the same view of the same frame.
bool same_view(const FrameRequest& a, const FrameRequest& b) {
  return same_camera(a.camera, b.camera) && a.width == b.width && a.height == b.height && a.mode == b.mode &&
         a.control == b.control && same_settings(a.settings, b.settings);
}

void validate(const FrameRequest& r) {
  if (r.width < 1 || r.height < 1 || r.width > 16384 || r.height > 16384)
    throw std::invalid_argument("frame size must be between 1x1 and 16384x16384, got " + std::to_string(r.width) +
                                "x" + std::to_string(r.height));
  if (!std::isfinite(r.deadline_ms) || r.deadline_ms <= 0.0 || r.deadline_ms > 600'000.0)
    throw std::invalid_argument("deadline must be a positive number of milliseconds (at most 600000)");
  if (r.encoding == ImageFormat::Exr) throw std::invalid_argument("frames stream as JPEG or PNG, not EXR");
}

}  // namespace

// A seeded book's costs are warm measurements; a session's first plan at a scale is cold
// (its buffers' first touches: a Buddha's 1/4 plan at 10 fps read over its fine share and
// sent the views after it to 1/8), so it keeps the seed until the second.
bool FrameSession::cold_seeded_plan(int scale) {
  const bool seeded = !options_.initial_plan_ns.empty() || (options_.costs && !options_.costs->plan.empty());
  return seeded && planned_scales_.insert(scale).second;
}

FrameSession::FrameSession(std::shared_ptr<const Scene> scene, std::shared_ptr<const FeatureCache> cache,
                           ShadingSettings shading, Clock clock, SessionOptions options)
    : scene_(std::move(scene)), cache_(std::move(cache)), shading_(shading), clock_(std::move(clock)),
      options_(options) {
  if (!scene_) throw std::invalid_argument("frame session: no scene");
  const auto default_reserve = [&] {
    return PostTraceReserve(options.initial_reserve_ns, options.reserve_margin, options.reserve_min_margin_ns);
  };
  for (PostTraceReserve& r : costs_.post_trace) r = default_reserve();
  if (!options_.initial_plan_ns.empty()) {  // from the coarsest, as admission reckons (FixedCosts)
    costs_.plan = PlanScaleBook(options_.initial_plan_ns);
    costs_.plan_scale = kCoarsestPlanScale;
  }
  if (options_.costs) {  // what another session learnt, under this one's reserve margins
    const PlanScaleBook given_plans = costs_.plan;  // initial_plan_ns's, where the seed has none
    const int given_scale = costs_.plan_scale;
    costs_ = *options_.costs;
    if (costs_.plan.empty()) costs_.plan = given_plans, costs_.plan_scale = given_scale;
    else if (costs_.plan_scale <= 0) costs_.plan_scale = kCoarsestPlanScale;
    if (!costs_.plan.empty()) last_plan_ns_ = int64_t(costs_.plan.estimate(costs_.plan_scale));
    for (size_t i = 0; i < kFrameEncodings; ++i) {
      if (costs_.post_trace_measured[i])
        costs_.post_trace[i].set_margins(options_.reserve_margin, options_.reserve_min_margin_ns);
      else
        costs_.post_trace[i] = default_reserve();
    }
  }
  // The session's own look less AO, specular and glass bounces; its shadows stay: at 60 fps
  // on the Buddha and the dragon, the lattice without them cost SSIM 0.012-0.014 and FLIP
  // x1.27 for one ray more a pixel.
  coarse_shading_ = shading_;
  coarse_shading_.preset = shading_.shadows ? ShadingPreset::Fast : ShadingPreset::Primary;
  coarse_shading_.ao_samples = 0;
  coarse_shading_.specular = false;
  coarse_shading_.bounces = 0;
  has_reduced_ = shading_.ao_samples > 1 || scene_->data().volume;
  if (!scene_->data().volume)
    reduced_cost_share_ = covered_pixel_rays(shading_.shadows, reduced_ao_samples(shading_.ao_samples)) /
                          covered_pixel_rays(shading_.shadows, shading_.ao_samples);
  // Marching is a volume's whole cost: "primary rays" alone would be no cheaper.
  if (scene_->data().volume) coarse_shading_.volume = coarser_volume(4.0f);
}

std::shared_ptr<const VolumeStyle> FrameSession::coarser_volume(float step_factor) const {
  const VolumeStyle& base = volume_style_of(shading_);
  VolumeStyleOptions o = base.options();
  o.step *= step_factor;
  auto style = std::make_shared<const VolumeStyle>(base.tf(), o);
  style->occupancy(scene_->data().volume);  // now, not inside a frame's trace
  return style;
}

const ShadingSettings& FrameSession::reduced_shading() {
  if (!reduced_shading_) {  // made on first use: a session never short of time needs none
    ShadingSettings s = shading_;
    s.ao_samples = reduced_ao_samples(shading_.ao_samples);
    if (scene_->data().volume) s.volume = coarser_volume(2.0f);
    reduced_shading_ = s;
  }
  return *reduced_shading_;
}

std::optional<ImageRGBf> FrameSession::progressive_image() const {
  if (!state_) return std::nullopt;
  ImageRGBf image;
  reconstruct_fractal(state_->samples, image);
  return image;
}

void FrameSession::calibrate(int width, int height, ImageFormat encoding) {
  SampleSet empty(width, height);
  int64_t worst = 0, best = INT64_MAX;
  for (int round = 0; round < 2; ++round) {  // the first round also pays for first touches
    const int64_t t0 = clock_();
    const ImageRGB8 shown = reconstruct_shown(empty);
    if (encoding == ImageFormat::Png) encode_png(shown); else encode_jpeg(shown, 85);
    worst = std::max(worst, clock_() - t0);
    best = std::min(best, clock_() - t0);
  }
  costs_.post_stages_ns[encoding_index(encoding)] = double(best);
  costs_.post_trace[encoding_index(encoding)] = PostTraceReserve(worst, options_.reserve_margin, options_.reserve_min_margin_ns);
  costs_.post_trace_measured[encoding_index(encoding)] = true;
}

FrameCosts FrameSession::costs() const { return costs_; }

FrameSession::LeastFrame FrameSession::least_frame(ImageFormat encoding) const {
  const size_t e = encoding_index(encoding);
  const double plan = costs_.plan.estimate(kCoarsestPlanScale);
  const double per_pixel = costs_.coarse_ns_per_pixel > 0.0 ? costs_.coarse_ns_per_pixel : costs_.ns_per_pixel;
  if (!(plan > 0.0) || !(costs_.post_stages_ns[e] > 0.0) || !(per_pixel > 0.0) || costs_.base_rays == 0) return {};
  // Short of time a view goes without its lines (their visibility and splats too).
  const FeatureStageNs lines = costs_.features.estimate(kCoarsestPlanScale);
  const double bare_plan = std::max(0.0, plan - double(lines.lines + lines.visibility + lines.splats));
  return {bare_plan, double(least_lattice(costs_.base_rays)) * per_pixel, costs_.post_stages_ns[e]};
}

void FrameSession::fade_least_frame(double factor) {
  for (double& ns : costs_.post_stages_ns) ns *= factor;
  costs_.coarse_ns_per_pixel *= factor;
}

size_t FrameSession::least_lattice(size_t base_rays) const {
  const size_t part = std::max<size_t>(1, options_.least_lattice_part);
  return (base_rays + part - 1) / part;
}

void FrameSession::forget_view() {
  if (state_) state_->kept = false;
}

FinishedRow FrameSession::display_rows_into(ImageRGB8& shown) const {
  return [this, &shown](int y, const float* row) {
    display_.to_display_rows(row, shown.width, 1, shown.pixel(0, y));
  };
}

ImageRGB8 FrameSession::reconstruct_shown(const SampleSet& samples) const {
  ImageRGB8 shown(samples.width(), samples.height());
  if (std::isnan(samples.background[0])) {
    reconstruct_fractal_rows(samples, display_rows_into(shown));
    return shown;
  }
  // Background pixels keep the colour they went in with (SampleSet::background): their code
  // is filled, not looked up, and the reconstruction leaves out the background far from the
  // rest; both were most of a mesh frame's post-trace time.
  const uint8_t* states = reinterpret_cast<const uint8_t*>(samples.state.data());
  reconstruct_fractal_rows(samples, [&](int y, const float* row) {
    display_.to_display_row_known(row, shown.width, states + size_t(y) * size_t(shown.width),
                                  uint8_t(SampleState::Background), samples.background, shown.pixel(0, y));
  }, true);
  return shown;
}

RenderedFrame FrameSession::finish(const FrameRequest& request, const ImageRGBf* image, FrameStats st,
                                   int64_t due_ns, int64_t post_start_ns, int64_t planned_stop_ns,
                                   ImageRGB8* shown) {
  RenderedFrame out;
  int64_t t = clock_();
  if (!shown && !image) throw std::logic_error("FrameSession::finish: a frame needs its image or its display codes");
  out.display = shown ? std::move(*shown) : display_.to_display(*image);
  st.display_ms = ns_to_ms(clock_() - t);
  t = clock_();
  out.encoding = request.encoding;
  out.bytes = request.encoding == ImageFormat::Png ? encode_png(out.display)
                                                   : encode_jpeg(out.display, request.jpeg_quality);
  st.encode_ms = ns_to_ms(clock_() - t);
  const int64_t done = clock_();
  // What the reserve must cover: from the planned stop to done. A frame whose trace ended
  // before its stop (queue done, ray cap, warm-up) had no claim in flight then, which a
  // stopped frame has: one worker's last claim is added for it.
  int64_t after_stop = done - planned_stop_ns;
  if (post_start_ns < planned_stop_ns) after_stop = done - post_start_ns + costs_.claim_ns;
  const size_t e = encoding_index(request.encoding);
  costs_.post_trace[e].record(after_stop);
  costs_.post_trace_measured[e] = true;
  const double stages = (st.reconstruct_ms + st.display_ms + st.encode_ms) * 1e6;
  // A session's first frame in an encoding touches its buffers for the first time: its
  // stages say what a cold frame costs, not the least a warm one does (and a least figure
  // over the deadline refuses the very frames that would teach it otherwise).
  if (encoded_frames_[e]++ > 0 || !(costs_.post_stages_ns[e] > 0.0))
    costs_.post_stages_ns[e] = running_mean(costs_.post_stages_ns[e], stages);
  st.frame_ms = ns_to_ms(done - request.arrival_ns);
  st.missed = done > due_ns;
  st.overshoot_ms = std::max(0.0, ns_to_ms(done - due_ns));
  out.stats = st;
  return out;
}

RenderedFrame FrameSession::render_full_in_parts(const FrameRequest& req, const PartRunner& run) {
  validate(req);
  state_.reset();
  const int64_t due = req.arrival_ns + ms_to_ns(req.deadline_ms);
  const TraceContext ctx(*scene_, req.camera, shading_, req.width, req.height);
  ImageRGBf image(req.width, req.height);
  FrameStats st;
  st.deadline_ms = req.deadline_ms;
  const int tiles = full_frame_tiles(req.width, req.height);
  int64_t traced_ns = 0;
  for (int first = 0; first < tiles;) {
    // By the last parts' cost per tile; 16 tiles (4096 pixels) before one is known.
    const int n = full_ns_per_tile_ > 0.0 ? std::clamp(int(double(kFullPartNs) / full_ns_per_tile_), 1, tiles) : 16;
    const int end = std::min(tiles, first + n);
    run([&] {
      const int64_t t0 = clock_();
      st.rays += render_full_tiles(ctx, image, first, end);
      const int64_t took = clock_() - t0;
      traced_ns += took;
      full_ns_per_tile_ = running_mean(full_ns_per_tile_, double(took) / double(end - first));
    });
    first = end;
  }
  st.trace_ms = ns_to_ms(traced_ns);
  st.pixels_traced = st.rays_this_frame = size_t(req.width) * size_t(req.height);
  st.traced_fraction = 1.0;
  st.converged = true;
  RenderedFrame out;
  run([&] {
    const int64_t post = clock_();
    out = finish(req, &image, st, due, post, post);
  });
  return out;
}

RenderedFrame FrameSession::render(const FrameRequest& req) {
  validate(req);
  const PostTraceReserve& reserve = costs_.post_trace[encoding_index(req.encoding)];
  const int64_t due = req.arrival_ns + ms_to_ns(req.deadline_ms);
  const TraceContext ctx(*scene_, req.camera, shading_, req.width, req.height);
  const double frame_pixels = double(req.width) * double(req.height);
  FrameStats st;
  st.deadline_ms = req.deadline_ms;

  if (req.mode == SamplingMode::Full) return render_full_in_parts(req, [](const std::function<void()>& part) { part(); });

  if (req.mode == SamplingMode::Subsample) {  // the paper's baseline: the largest k that fits
    state_.reset();
    const int64_t t_start = clock_();
    if (subsample_ns_per_pixel_ <= 0.0) {  // probe at 1/8 resolution once
      const int pw = std::max(1, req.width / 8), ph = std::max(1, req.height / 8);
      ImageRGBf probe;
      const int64_t t0 = clock_();
      render_full(TraceContext(*scene_, req.camera, shading_, pw, ph), probe);
      subsample_ns_per_pixel_ = double(clock_() - t0) / (double(pw) * double(ph));
    }
    const double budget_ns = double(due - clock_() - reserve.reserve_ns());
    // The largest frame of the same aspect whose trace fits the budget.
    // The dearest pixel of the last few frames, and 20 % more: the trace cannot stop early,
    // and from one view to the next of an orbit its cost per pixel moves by up to 20 % (the
    // mean of the last two let the baseline run 10-20 % past its budget at 10 fps).
    double per_pixel = subsample_ns_per_pixel_;
    for (const double v : subsample_recent_) per_pixel = std::max(per_pixel, v);
    per_pixel *= 1.2;
    const double fraction = std::clamp(budget_ns / (per_pixel * frame_pixels), 1e-4, 1.0);
    const SubsampleSize low = subsample_size(req.width, req.height, fraction);
    const int lw = low.width, lh = low.height;
    ImageRGBf small;
    const int64_t t0 = clock_();
    st.rays = render_full(TraceContext(*scene_, req.camera, shading_, lw, lh), small);
    const int64_t traced = clock_() - t0;
    subsample_ns_per_pixel_ = double(traced) / (double(lw) * double(lh));
    subsample_recent_[subsample_next_++ % subsample_recent_.size()] = subsample_ns_per_pixel_;
    st.trace_ms = ns_to_ms(traced);
    st.budget_ms = budget_ns / 1e6;
    st.subsample_scale = double(lw) / double(req.width);
    st.pixels_traced = st.rays_this_frame = size_t(lw) * size_t(lh);
    st.traced_fraction = double(st.pixels_traced) / frame_pixels;
    st.plan_ms = ns_to_ms(t0 - t_start);
    const int64_t post = clock_();
    ImageRGB8 shown(req.width, req.height);  // the display transform row by row, as adaptive frames do
    upscale_bilinear_rows(small, req.width, req.height, display_rows_into(shown));
    st.reconstruct_ms = ns_to_ms(clock_() - post);
    return finish(req, nullptr, st, due, post, post, &shown);
  }

  // Adaptive / Pattern: plan once per view, then trace until the budget, frame after frame.
  const bool refined = state_ && state_->kept && same_view(state_->request, req);
  const int64_t t_plan = clock_();
  const bool reactive = req.control == ControlMode::Reactive;
  if (!refined || reactive) {
    auto p = std::make_shared<Progressive>();
    p->request = req;
    AdaptiveSettings settings = req.settings;
    settings.mode = req.mode;
    if (reactive) {
      if (!reactive_a00_) reactive_a00_ = req.settings.alpha.a00;
      settings.threshold = -*reactive_a00_;
    }
    if (options_.plan_scale_follows_deadline) {  // the plan's resolution follows the deadline
      const int scale = choose_plan_scale(costs_.plan, costs_.plan_scale, settings.featurebuf.scale,
                                          double(ms_to_ns(req.deadline_ms)));
      costs_.plan_scale = scale;
      settings.featurebuf.scale = scale;
    }
    // The lines, their visibility and their splats only refine the order: when, by the last
    // whole plan's times at this scale, they and the queue after them would end past the
    // trace's stop (a slow machine this frame, or a deadline too short for them), the view
    // goes without. Each view that goes without lowers that estimate by a tenth, so that a
    // slow moment does not keep the lines away for good. (Going without whenever they would
    // take half the time to the stop cost SSIM at 45 fps: that time includes the lattice.)
    // They also go when they would take more than SessionOptions::lines_share_max of the
    // time the frame has past its base lattice, the only rays whose order they decide; that
    // estimate fades by 2 % a view, so the lines are weighed again now and then.
    const int64_t plan_stop = due - reserve.reserve_ns() - costs_.queue_ns;
    FeatureStageNs& cost = costs_.features.at(settings.featurebuf.scale);
    // Background pixels join the queue only once it is exhausted (a still camera
    // converging): a moving camera never pays for ordering them. Only the part of the queue
    // this frame could trace four times over is written now (by the last views' cost per
    // pixel; all of it before one is known), the rest when a frame gets there.
    const double to_stop_ns = double(due - reserve.reserve_ns() - clock_());
    const size_t eager = reactive || !(costs_.ns_per_pixel > 0.0)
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
      if (next == PlanStage::Visibility || reactive) return false;
      const size_t base = costs_.base_size == std::pair{req.width, req.height} ? costs_.base_rays : 0;
      not_worth = !lines_worth_their_time(rest, plan_stop - now - depth, base, costs_.ns_per_pixel, options_.lines_share_max);
      return not_worth;
    }, eager);
    if (!p->plan.coverage_only && !scene_->data().volume) cost.depth = ms_to_ns(p->plan.depth_ms);
    st.features_skipped = p->plan.features_skipped;
    st.lines_not_worth = not_worth;
    st.coverage_only = p->plan.coverage_only;
    if (not_worth) {  // weighed again once the estimate has faded; the plan's scale stays
      cost.fade(98, 100);
    } else if (p->plan.features_skipped) {
      cost.fade(9, 10);
      // No time for the lines at this scale: the next view tries them at a coarser one.
      if (options_.plan_scale_follows_deadline && costs_.plan_scale < kCoarsestPlanScale) costs_.plan_scale *= 2;
    } else if (p->plan.visible_segments > 0) {
      cost = {ms_to_ns(p->plan.lines_ms), ms_to_ns(p->plan.visibility_ms), ms_to_ns(p->plan.featurebuf_ms), cost.depth};
    }
    if (refined) {  // reactive, still view: keep every sample, trace only what the new threshold adds
      p->samples = std::move(state_->samples);
      std::erase_if(p->plan.order, [&](uint32_t px) { return p->samples.state[px] == SampleState::Traced; });
      p->plan.bucket_begin.clear();
    } else {
      const int64_t t_samples = clock_();
      if (state_) {  // reuse the last view's buffers: no new pages to fault in every frame
        p->samples = std::move(state_->samples);
      }
      reset_samples(p->samples, p->plan, ctx);
      st.samples_ms = ns_to_ms(clock_() - t_samples);
    }
    costs_.queue_ns = ms_to_ns(p->plan.queue_ms + st.samples_ms);
    st.depth_ms = p->plan.depth_ms;
    st.lines_ms = p->plan.lines_ms;
    st.visibility_ms = p->plan.visibility_ms;
    st.featurebuf_ms = p->plan.featurebuf_ms;
    st.queue_ms = p->plan.queue_ms;
    state_ = std::move(p);
  }
  Progressive& s = *state_;
  st.refined = refined;
  st.featurebuf_scale = s.plan.featurebuf.scale;
  st.plan_ms = ns_to_ms(clock_() - t_plan);
  if (!refined && !st.features_skipped) {  // a plan cut short says nothing of what a whole one costs
    last_plan_ns_ = std::max<int64_t>(1, clock_() - t_plan);
    const int scale = state_->plan.featurebuf.scale;
    if (!cold_seeded_plan(scale)) costs_.plan.record(scale, last_plan_ns_);
  } else if (!refined) {
    // A plan cut short costs at least what it took: a book that guesses less would send the
    // next views back to this scale, over and over (a CT volume's depth pass at 1/2).
    const int scale = state_->plan.featurebuf.scale;
    const int64_t took = clock_() - t_plan;
    if (!cold_seeded_plan(scale) && double(took) > costs_.plan.estimate(scale)) costs_.plan.record(scale, took);
  }

  // Once the queue is exhausted: first what the feature buffer called background (so the
  // converged frame is the full render even where the buffer's coarser coverage was wrong),
  // then the pixels traced at reduced quality, again at full quality. True: something queued.
  auto queue_the_rest = [&] {
    if (reactive || s.cursor != s.plan.order.size()) return false;
    if (!s.background_queued) {
      s.background_queued = true;
      const size_t n = s.plan.order.size();
      for (uint32_t px = 0; px < uint32_t(s.samples.state.size()); ++px)
        if (s.samples.state[px] == SampleState::Background) s.plan.order.push_back(px);
      if (s.plan.order.size() > n) return true;
    }
    if (s.reduced.empty()) return false;
    std::vector<uint32_t> again;
    for (const auto& [a, b] : s.reduced) again.insert(again.end(), s.plan.order.begin() + a, s.plan.order.begin() + b);
    s.plan.order.insert(s.plan.order.end(), again.begin(), again.end());
    s.reduced.clear();
    return true;
  };
  queue_the_rest();
  const int64_t stop = due - reserve.reserve_ns();
  st.budget_ms = std::max(0.0, ns_to_ms(stop - clock_()));
  const size_t before = s.cursor;
  const int64_t t_trace = clock_();
  // A stop already past when tracing began (the plan ran over) counts from then: the plan's
  // overrun is not post-trace work, and counting it would feed back into an ever larger reserve.
  int64_t planned_stop = std::max(stop, t_trace);
  const size_t cap = req.max_rays ? before + req.max_rays : SIZE_MAX;
  DeadlineTraceOptions trace_options = options_.trace;
  trace_options.yield_ns = req.yield_ns;
  trace_options.crew = req.crew;
  trace_options.keep_alive = scene_;
  // Claims that end at the stop, by one worker's time per ray: the frames' recent cost per
  // pixel with all workers tracing, times their number.
  const int tracers = req.crew && req.crew->helpers() > 0 ? req.crew->helpers()
                      : options_.trace.workers > 0       ? options_.trace.workers
                                                         : tbb::this_task_arena::max_concurrency();
  trace_options.worker_ns_per_ray = costs_.ns_per_pixel * double(tracers);
  // Too little time for the base lattice at full quality: trace it with the cheap look first
  // (primary + Lambert + shadow), so the frame is coarse rather than empty. The cursor does
  // not move for these, so later frames of the view trace them again at full quality. A
  // quarter of the lattice (spread over the frame: the queue's order is random) goes out
  // whatever the clock says, so no frame is empty; the rest stops at the clock, and when the
  // plan ran late it may eat into the reserve's margin, never into the bound itself: a
  // lattice cut short reconstructs from the part that was traced.
  st.base_rays = s.plan.bucket_begin.size() > 1 ? s.plan.bucket_begin[1] : 0;
  if (!refined && !reactive) {
    costs_.base_rays = st.base_rays;
    costs_.base_size = {req.width, req.height};
  }
  const size_t base = std::min(cap, st.base_rays);
  int64_t t_full = t_trace;  // when the full-quality tracing began, for the cost of its pixels
  if (!reactive && s.cursor == 0 && base_lattice_needs_coarse_look(double(stop - t_trace), base, costs_.ns_per_pixel)) {
    const TraceContext cheap(*scene_, req.camera, coarse_shading_, req.width, req.height);
    DeadlineTraceOptions coarse_options = trace_options;
    coarse_options.reduced = nullptr;
    coarse_options.worker_ns_per_ray = 0.0;  // the cheap look costs a fraction of a full pixel: whole chunks
    coarse_options.yield_ns = nullptr;  // the least a frame sends is not given up for another frame
    const size_t least = least_lattice(base);
    const DeadlineTraceResult first = trace_until(cheap, s.plan.order.data(), 0, least, s.samples, clock_,
                                                  std::numeric_limits<int64_t>::max(), coarse_options);
    coarse_options.yield_ns = trace_options.yield_ns;
    const int64_t coarse_stop = options_.lattice_into_margin ? std::max(stop, due - reserve.bound_ns()) : stop;
    const DeadlineTraceResult rest = trace_until(cheap, s.plan.order.data(), least, base, s.samples, clock_,
                                                 coarse_stop, coarse_options);
    st.rays += first.rays;
    st.rays += rest.rays;
    st.coarse_base = true;
    // Past the stop on purpose: the reserve must learn from the coarse pass's own stop, or
    // the pass's time feeds a larger reserve, which makes the next frames coarse too.
    if (rest.stopped_ns > stop) planned_stop = std::max(planned_stop, coarse_stop);
    t_full = clock_();
    if (rest.end > 0) {  // what the least frame's lattice costs (least_frame_ns)
      const double ns = double(t_full - t_trace) / double(rest.end);
      costs_.coarse_ns_per_pixel = running_mean(costs_.coarse_ns_per_pixel, ns);
    }
  }
  // The quality knob: only while a view is new (a still view's passes are all full quality),
  // from a chunk boundary so that exactly [reduced_from, end) is known to be reduced.
  size_t reduced_bucket = size_t(std::max(0, req.reduced_quality_bucket));
  if (req.reduced_quality_bucket == 0 && !scene_->data().volume &&
      view_short_of_time(double(stop - t_full), st.base_rays, costs_.ns_per_pixel, options_.reduce_below_lattices))
    reduced_bucket = 1;  // every ray past the lattice at reduced quality
  std::optional<TraceContext> reduced_ctx;
  size_t reduced_from = SIZE_MAX;
  if (has_reduced_ && !refined && !reactive && reduced_bucket > 0 && reduced_bucket < s.plan.bucket_begin.size()) {
    reduced_ctx.emplace(*scene_, req.camera, reduced_shading(), req.width, req.height);
    const size_t chunk = std::max<size_t>(1, trace_options.chunk);
    const size_t from = std::max<size_t>(s.plan.bucket_begin[reduced_bucket], s.cursor);
    reduced_from = s.cursor + (from - s.cursor + chunk - 1) / chunk * chunk;
    trace_options.reduced = &*reduced_ctx;
    trace_options.reduced_from = reduced_from;
  }
  // Trace until the budget; a queue exhausted with time to spare goes on with the rest
  // (background, then reduced pixels at full quality) in the same frame. A frame that
  // reaches the unwritten part of the queue writes it first (its time is not the pixels').
  int64_t stopped = t_trace, completing_ns = 0;
  for (;;) {
    if (s.cursor >= s.plan.queue_filled) {
      const int64_t t = clock_();
      complete_queue(s.plan, &queue_scratch_);
      completing_ns += clock_() - t;
      st.queue_completed = true;
    }
    const size_t end = std::min({s.plan.order.size(), cap, s.plan.queue_filled});
    const DeadlineTraceResult traced =
        trace_until(ctx, s.plan.order.data(), s.cursor, end, s.samples, clock_, stop, trace_options);
    if (trace_options.reduced && traced.end > reduced_from) {
      s.reduced.emplace_back(reduced_from, traced.end);
      st.reduced_rays += traced.end - reduced_from;
    }
    s.cursor = traced.end;
    // Dropped chunks go to the end of the queue: the view is not done until they are traced.
    for (const auto& [a, b] : traced.abandoned) {
      const std::vector<uint32_t> again(s.plan.order.begin() + std::ptrdiff_t(a), s.plan.order.begin() + std::ptrdiff_t(b));
      s.plan.order.insert(s.plan.order.end(), again.begin(), again.end());
      st.abandoned_rays += b - a;
    }
    st.rays += traced.rays;
    stopped = traced.stopped_ns;
    trace_options.reduced = nullptr;  // what follows is full quality
    const bool at_unwritten = s.cursor >= s.plan.queue_filled;
    if (s.cursor >= cap || clock_() >= stop || !(at_unwritten || queue_the_rest())) break;
  }
  st.trace_ms = ns_to_ms(stopped - t_trace);
  if (s.cursor > before) {  // the cost of a full-quality pixel, for the test above
    // Not counting the coarse pass: its time over the few full pixels after it made the
    // next views coarse too (the dragon at 60 fps went coarse in 58 frames of 60). Reduced
    // pixels count at their share of a full one's rays.
    const double full_pixels = double(s.cursor - before - st.reduced_rays) + double(st.reduced_rays) * reduced_cost_share_;
    const double ns = double(stopped - t_full - completing_ns) / std::max(1.0, full_pixels);
    costs_.ns_per_pixel = running_mean(costs_.ns_per_pixel, ns);
  }
  {  // one worker's last claim at the stop, for the reserve of a frame that ends before it
    const double worker_ns = trace_options.worker_ns_per_ray > 0.0 ? trace_options.worker_ns_per_ray
                                                                   : costs_.ns_per_pixel * double(tracers);
    costs_.claim_ns = int64_t(worker_ns * double(claim_size(trace_options, 0)));
  }
  st.rays_this_frame = s.cursor - before - st.abandoned_rays;
  st.pixels_traced = s.samples.traced_count();
  st.traced_fraction = double(st.pixels_traced) / frame_pixels;
  const bool queue_done = s.cursor == s.plan.order.size();
  st.converged = st.pixels_traced == size_t(frame_pixels) && s.reduced.empty() && queue_done;
  if (!s.plan.bucket_begin.empty()) {
    int b = 0;
    while (b + 1 < int(s.plan.bucket_begin.size()) && s.plan.bucket_begin[size_t(b) + 1] <= s.cursor) ++b;
    st.buckets_done = b;
  }

  const int64_t post = clock_();
  // Every view reconstructs (the mask and the feature buffer show something else), so the
  // reserve learns the same post-trace time whatever a viewer looks at.
  ImageRGB8 view = reconstruct_shown(s.samples);
  st.reconstruct_ms = ns_to_ms(clock_() - post);
  if (req.view == FrameView::Mask) {
    view = traced_mask_image(s.samples);
  } else if (req.view == FrameView::FeatureBuffer) {  // nearest upscale to the frame size
    const ImageRGB8 fb = feature_buffer_image(s.plan.featurebuf);
    view = ImageRGB8(req.width, req.height);
    for (int y = 0; y < req.height; ++y)
      for (int x = 0; x < req.width; ++x) {
        const uint8_t* src = fb.pixel(std::min(x / s.plan.featurebuf.scale, fb.width - 1),
                                      std::min(y / s.plan.featurebuf.scale, fb.height - 1));
        uint8_t* dst = view.pixel(x, y);
        dst[0] = src[0]; dst[1] = src[1]; dst[2] = src[2];
      }
  }
  RenderedFrame out = finish(req, nullptr, st, due, post, planned_stop, &view);

  if (req.control == ControlMode::Reactive) {  // paper §5: fewer rays when late, more with headroom
    float lo, hi;
    req.settings.alpha.range(lo, hi);
    const float step = options_.reactive_step;
    float a00 = *reactive_a00_;
    if (out.stats.frame_ms > 0.9 * req.deadline_ms || !queue_done) a00 -= step;
    else if (out.stats.frame_ms < 0.6 * req.deadline_ms) a00 += step;
    reactive_a00_ = std::clamp(a00, -hi - 1.0f, -lo + 1.0f);
    out.stats.reactive_a00 = *reactive_a00_;
  }
  return out;
}

}  // namespace hardline
