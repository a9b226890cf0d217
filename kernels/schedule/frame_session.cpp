#include "schedule/frame_session.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>

#include "schedule/frame_stages.h"
#include "trace/render_full.h"
#include "trace/trace_pixels.h"
#include "trace/volume_render.h"

namespace hardline {

namespace {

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

void run_in_place(const std::function<void()>& part) { part(); }

}  // namespace

bool same_view(const FrameRequest& a, const FrameRequest& b) {
  return same_camera(a.camera, b.camera) && a.width == b.width && a.height == b.height && a.mode == b.mode &&
         a.control == b.control && same_settings(a.settings, b.settings);
}

void validate_frame_request(const FrameRequest& r) {
  if (r.width < 1 || r.height < 1 || r.width > 16384 || r.height > 16384)
    throw std::invalid_argument("frame size must be between 1x1 and 16384x16384, got " + std::to_string(r.width) +
                                "x" + std::to_string(r.height));
  if (!std::isfinite(r.deadline_ms) || r.deadline_ms <= 0.0 || r.deadline_ms > 600'000.0)
    throw std::invalid_argument("deadline must be a positive number of milliseconds (at most 600000)");
  if (r.encoding == ImageFormat::Exr) throw std::invalid_argument("frames stream as JPEG or PNG, not EXR");
  if (r.still_spp < 1 || r.still_spp > 1024)
    throw std::invalid_argument("samples per pixel must be in [1, 1024], got " + std::to_string(r.still_spp));
}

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

size_t FrameSession::reuse_bytes() const {
  size_t bytes = reuse_.bytes();
  if (state_) bytes += state_->samples.surfaces.capacity() * sizeof(SurfaceSample) + state_->samples.reused.capacity();
  return bytes;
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

double FrameSession::plan_ns_for(double deadline_ms) const {
  if (costs_.plan.empty()) return double(plan_estimate_ns());
  const int scale = options_.plan_scale_follows_deadline
                        ? choose_plan_scale(costs_.plan, costs_.plan_scale, FeatureBufferOptions{}.scale,
                                            double(ms_to_ns(deadline_ms)))
                        : FeatureBufferOptions{}.scale;
  return costs_.plan.estimate(scale);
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
    costs_.post_stages_ns[e] = std::max(stages, kPostHighDecay * costs_.post_stages_ns[e]);
  st.frame_ms = ns_to_ms(done - request.arrival_ns);
  st.missed = done > due_ns;
  st.overshoot_ms = std::max(0.0, ns_to_ms(done - due_ns));
  out.stats = st;
  return out;
}

RenderedFrame FrameSession::render_full_in_parts(const FrameRequest& req, const PartRunner& run) {
  validate_frame_request(req);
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
    const int n = full_ns_per_tile_ > 0.0 ? int(std::clamp(double(kFullPartNs) / full_ns_per_tile_, 1.0, double(tiles))) : 16;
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
  validate_frame_request(req);
  const TraceContext ctx(*scene_, req.camera, shading_, req.width, req.height);  // throws for a bad camera first
  if (req.mode == SamplingMode::Full) return render_full_in_parts(req, run_in_place);
  if (req.mode == SamplingMode::Subsample) return render_subsampled(req);
  // Adaptive / Pattern: plan once per view, then trace until the budget, frame after frame.
  FrameStats st;
  st.deadline_ms = req.deadline_ms;
  TraceRun run;
  run.due = req.arrival_ns + ms_to_ns(req.deadline_ms);
  run.stop = run.due - reserve_of(req).reserve_ns();
  plan_view(req, ctx, run, st);                // the feature buffer and the ray queue, once a view
  if (accumulating(req, run)) return accumulate_samples(req, ctx, run, st);  // past one sample a pixel
  begin_trace(req, run, st);                   // the budget and the trace's options
  trace_base_lattice_coarse(req, run, st);     // when there is no time for it at full quality
  pick_reduced_quality(req, run, st);          // a new view short of time: fewer AO rays past the lattice
  trace_until_stop(ctx, run, st);              // the queue in priority order until the stop
  learn_trace_costs(req, run, st);             // a full pixel's cost, the claim in flight at the stop
  const int64_t post = clock_();
  ImageRGB8 view = reconstruct_view(req, post, st);  // the fractal reconstruction and display transform
  RenderedFrame out = finish(req, nullptr, st, run.due, post, run.planned_stop, &view);  // encode, learn the reserve
  if (run.reactive) adapt_reactive_threshold(req, run, out);
  return out;
}

ImageRGB8 FrameSession::reconstruct_view(const FrameRequest& req, int64_t post, FrameStats& st) const {
  const Progressive& s = *state_;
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
  return view;
}

// Paper §5: fewer rays when late, more with headroom.
void FrameSession::adapt_reactive_threshold(const FrameRequest& req, const TraceRun& run, RenderedFrame& out) {
  float lo, hi;
  req.settings.alpha.range(lo, hi);
  const float step = options_.reactive_step;
  float a00 = *reactive_a00_;
  if (out.stats.frame_ms > 0.9 * req.deadline_ms || !run.queue_done) a00 -= step;
  else if (out.stats.frame_ms < 0.6 * req.deadline_ms) a00 += step;
  reactive_a00_ = std::clamp(a00, -hi - 1.0f, -lo + 1.0f);
  out.stats.reactive_a00 = *reactive_a00_;
}

}  // namespace hardline
