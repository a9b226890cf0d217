#pragma once
// One viewer's stream of frames under a hard deadline (paper §5, docs/design.md "Deadline
// accounting"). A frame is due at arrival + deadline; tracing gets what is left after the
// time already spent (lines, feature buffer, queue) and a calibrated reserve for what comes
// after it (reconstruction, display, encoding). While camera, size and settings stay the
// same, the next frame continues the queue where it stopped and keeps every sample: the
// image converges to the full render, and the session reports when it has.
#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <utility>
#include <vector>

#include "color/display_transform.h"
#include "image/encode.h"
#include "schedule/adaptive_frame.h"
#include "schedule/deadline_trace.h"
#include "schedule/feature_cost_book.h"
#include "schedule/frame_costs.h"
#include "schedule/frame_clock.h"
#include "schedule/plan_scale_book.h"
#include "schedule/post_trace_reserve.h"
#include "reuse/reproject.h"

namespace hardline {

enum class ControlMode {
  HardDeadline,  // the bucketed queue, cut by the clock
  Reactive,      // threshold mode, a00 nudged from the previous frame's time (coherent sequences)
};

// What the frame shows: the image, or what the method chose (paper Fig. 7 top row, §4.1).
enum class FrameView { Color, Mask, FeatureBuffer };

struct FrameRequest {
  Camera camera;
  int width = 1024, height = 768;
  double deadline_ms = 33.3;
  int64_t arrival_ns = 0;  // on the session's clock
  SamplingMode mode = SamplingMode::Adaptive;  // Adaptive, Pattern or Subsample
  ControlMode control = ControlMode::HardDeadline;
  AdaptiveSettings settings;  // priorities, features, seed (mode and ray_fraction unused)
  ImageFormat encoding = ImageFormat::Jpeg;
  int jpeg_quality = 85;
  FrameView view = FrameView::Color;
  size_t max_rays = 0;  // a cap on the rays one frame traces (0: the deadline alone decides)
  const std::atomic<int64_t>* yield_ns = nullptr;  // see DeadlineTraceOptions::yield_ns
  TraceCrew* crew = nullptr;                        // see DeadlineTraceOptions::crew (FrameScheduler's)
  // Called when the trace stops at yield_ns before its own stop: runs the frames due sooner
  // (FrameScheduler::run_sooner) and returns whether it ran any, in which case the trace goes
  // on to its stop (a 100 ms still among 30 fps streams traces between their frames, not
  // until the first of them). Their time is not this frame's: the costs leave it out.
  std::function<bool()> give_way;
  // Paper §3's per-ray quality knob: in a new view's frames, buckets from this one on
  // (of 64, by falling priority) trace at reduced quality (volume step x2, AO samples / 2);
  // a still view re-traces them at full quality before it converges. -1: always full.
  // 0, the default: the session decides (SessionOptions::reduce_below_lattices): on a mesh
  // with AO, a view short of time traces past its base lattice with half the AO samples; a
  // volume always at full quality, since on the CT volumes the doubled step shows slicing
  // bands that cost more SSIM than the extra rays win (bench/quality/run_fig8.py).
  int reduced_quality_bucket = 0;
  // A still view goes on past its 1-sample-per-pixel image (the full render) to this many
  // samples per pixel: each later pass at stratified points in every pixel with the next AO
  // rays (render_accumulated, which the converged view equals bit for bit), frame by frame
  // under the deadline. 1: stop at the full render.
  int still_spp = 1;
};

struct FrameStats {
  double deadline_ms = 0, budget_ms = 0;  // budget: the trace window this frame got
  double frame_ms = 0;                    // arrival to encoded bytes
  bool missed = false;                    // done after arrival + deadline
  double overshoot_ms = 0;                // max(0, done - due)
  // reconstruct_ms includes the display transform where it runs row by row inside the
  // reconstruction (or the subsample mode's upscale) of a colour view; display_ms is then 0.
  double plan_ms = 0, trace_ms = 0, reconstruct_ms = 0, display_ms = 0, encode_ms = 0;
  // The parts of plan_ms for a newly planned view (0 when the frame refined the last one).
  double depth_ms = 0, lines_ms = 0, visibility_ms = 0, featurebuf_ms = 0, queue_ms = 0, samples_ms = 0;
  size_t pixels_traced = 0;               // in total so far (progressive frames accumulate), not counting reused
  size_t reused_pixels = 0;               // samples shown from earlier views (SessionOptions::reuse_samples)
  double reuse_ms = 0;                    // reprojecting them (a part of plan_ms)
  ReuseStats reuse;                       // what became of the last view's samples (a new view's frame)
  size_t rays_this_frame = 0;             // primary rays traced by this frame
  size_t reduced_rays = 0;                // of which at reduced quality
  size_t abandoned_rays = 0;              // claimed by a descheduled helper, dropped, queued again
  size_t base_rays = 0;                   // the view's base lattice (the least a frame traces)
  double traced_fraction = 0;             // pixels_traced / frame pixels
  int buckets_done = 0;
  bool refined = false;                   // continued the previous frame's queue
  bool converged = false;                 // the view is done: the full render at FrameRequest::still_spp
  int samples_per_pixel = 1;              // the fewest samples any pixel has (past 1: accumulating)
  bool coarse_base = false;               // the base lattice went out in the coarse look first (no time)
  bool features_skipped = false;          // ordered from coverage alone: the plan ran late, or ...
  bool lines_not_worth = false;           // ... its lines were not worth their time (lines_share_max)
  bool coverage_only = false;             // went without lines from the start: coverage alone, no depth
  bool queue_completed = false;           // wrote the rest of a queue its view planned only in part
  float reactive_a00 = 0;
  double subsample_scale = 0;             // Subsample mode: low-resolution width / frame width
  int featurebuf_scale = 0;               // the feature buffer's scale this view was planned at
  RayCounters rays;
};

struct RenderedFrame {
  std::vector<uint8_t> bytes;  // encoded image
  ImageFormat encoding = ImageFormat::Jpeg;
  ImageRGB8 display;           // what was encoded (for tests and for --save-frames)
  FrameStats stats;
};

// Whether a new view's base lattice must go out in the coarse look (coarse_shading()) first:
// only when the time to the trace's stop does not cover a quarter of it at full quality.
// With that much, the frame traces as usual, and a lattice the clock cuts short is filled
// from its traced neighbours: a coarser frame in the right shading (bunny at 60 fps: SSIM
// 0.965 and FLIP 0.019 against 0.957 and 0.033 with the whole lattice coarse).
inline bool base_lattice_needs_coarse_look(double time_to_stop_ns, size_t base_rays, double ns_per_pixel) {
  return base_rays > 0 && time_to_stop_ns < double((base_rays + 3) / 4) * std::max(ns_per_pixel, 1.0);
}

// Whether a new view is short of time enough for the automatic quality knob: its time to
// the stop covers fewer than `below_lattices` base lattices at full quality (`ns_per_pixel`).
// Never before a cost per pixel is known, or with below_lattices <= 0.
inline bool view_short_of_time(double time_to_stop_ns, size_t base_rays, double ns_per_pixel, double below_lattices) {
  return below_lattices > 0.0 && ns_per_pixel > 0.0 && base_rays > 0 &&
         time_to_stop_ns < below_lattices * double(base_rays) * ns_per_pixel;
}

struct SessionOptions {
  DeadlineTraceOptions trace;  // its worker_ns_per_ray the session sets, frame by frame, from its own
  int64_t initial_reserve_ns = 8'000'000;  // until frames measure it
  // Over the 99.9th percentile: a share of the median post-trace time, at least the floor
  // (PostTraceReserve). At 640x480 on 2 cores a margin under 1.5 ms left 1 frame in 900 late.
  double reserve_margin = 0.5;
  int64_t reserve_min_margin_ns = 1'500'000;
  float reactive_step = 0.05f;
  // The lines only order the rays past the base lattice (which goes first either way): a new
  // view goes without them when, by their last cost, they would take more than this share of
  // the time it has past its lattice. The Buddha at 60 fps spent 1.6 ms on lines to order
  // ~550 rays past a 2650-ray lattice; without them it scored SSIM 0.9368 against 0.9324.
  // 0: only when they would run past the stop.
  double lines_share_max = 0.5;
  // The automatic quality knob (FrameRequest::reduced_quality_bucket 0): a new view of a
  // mesh with AO whose time to the stop, at full quality, covers fewer base lattices than
  // this traces every ray past its lattice with half the AO samples. Short of time, more
  // samples matter more than less noise in each; with time, the noise shows. 0: never.
  double reduce_below_lattices = 3.0;
  // A base lattice short of time may trace into the reserve's margin (never its bound), so a
  // stream's frame is coarse rather than sparse; false keeps the whole margin for the
  // post-trace work's tail (stills: no next frame makes up for a late one).
  bool lattice_into_margin = true;
  // The part of a new view's base lattice that goes out whatever the clock says, so no frame
  // is empty: one in this many of its points (4: a quarter). A still, which has no next frame
  // to make up for a late one, sends fewer (a sparser frame, on time).
  size_t least_lattice_part = 4;
  // Plan at a coarser feature buffer when planning eats the deadline (see plan_scale()).
  bool plan_scale_follows_deadline = true;
  // What a whole plan of this session's frames costs at each scale (ns), measured before it
  // (the server's calibration of its scene); empty: learnt from its own views. Given, the
  // first view plans at the scale admission reckoned with, not at the request's finest.
  std::map<int, double> initial_plan_ns;
  // What an earlier session of the same scene, size and look learnt (FrameSession::costs()):
  // this one starts from it, its first view planned and budgeted as that one's next would
  // be. Over initial_plan_ns and initial_reserve_ns where both are given.
  std::optional<FrameCosts> costs;
  // Sample reuse (reuse/reproject.h): a new view of a mesh starts from the last view's samples
  // that are still valid, and its rays go to the pixels without one first. Off for volumes
  // (their colour is gathered along the view ray) and in reactive control.
  bool reuse_samples = false;
  ReuseOptions reuse;
  // Frames larger than this reuse nothing: the store grows with the frame (its bound:
  // docs/engine.md "Sample reuse").
  size_t reuse_max_pixels = 1920 * 1080;

};

class FrameSession {
 public:
  FrameSession(std::shared_ptr<const Scene> scene, std::shared_ptr<const FeatureCache> cache, ShadingSettings shading,
               Clock clock = steady_clock_source(), SessionOptions options = {});

  RenderedFrame render(const FrameRequest& request);

  // A frame in SamplingMode::Full (every pixel, no deadline cut; render() calls this with
  // parts run in place) traced in parts of about kFullPartNs, each handed to `run`, which may
  // run other frames between them: the server's scheduler does, so a full frame never holds
  // the cores for longer than a part. The display transform and encoding are the last part.
  using PartRunner = std::function<void(const std::function<void()>& part)>;
  static constexpr int64_t kFullPartNs = 4'000'000;
  RenderedFrame render_full_in_parts(const FrameRequest& request, const PartRunner& run);

  // Measures reconstruction + display + `encoding` of a frame of this size once, so the
  // first deadline frame in that encoding already has a realistic reserve.
  void calibrate(int width, int height, ImageFormat encoding);
  // Whether `encoding`'s reserve was measured (calibrated, learnt from frames or seeded).
  bool calibrated(ImageFormat encoding) const { return costs_.post_trace_measured[encoding_index(encoding)]; }
  int64_t reserve_ns(ImageFormat encoding = ImageFormat::Jpeg) const {
    return costs_.post_trace[encoding_index(encoding)].reserve_ns();
  }
  // The reserve less its margin.
  int64_t post_trace_bound_ns(ImageFormat encoding = ImageFormat::Jpeg) const {
    return costs_.post_trace[encoding_index(encoding)].bound_ns();
  }
  // What this session has learnt, to seed another (SessionOptions::costs).
  FrameCosts costs() const;
  // The least a new view's frame in `encoding` takes: the coarsest plan without its lines,
  // the part of the base lattice that goes out whatever the clock says, in the coarse look
  // (SessionOptions::least_lattice_part), and the post-trace stages of the recent slow frames
  // (FrameCosts::post_stages_ns): a still admitted on a typical figure ran late whenever
  // its encoding did. Not the reserve's tail, which a refusal could never lower again
  // (fade_least_frame). All 0 while any of them is unknown.
  struct LeastFrame {
    double plan_ns = 0, lattice_ns = 0, post_ns = 0;
    double total_ns() const { return plan_ns + lattice_ns + post_ns; }
  };
  LeastFrame least_frame(ImageFormat encoding) const;
  double least_frame_ns(ImageFormat encoding) const { return least_frame(encoding).total_ns(); }
  // A frame refused on its least figure teaches nothing, so each refusal lowers the
  // figure's measured parts (the post-trace stages, the coarse pixel) by `factor`: a figure
  // raised by a slow moment does not refuse every later frame (served ones raise it again).
  void fade_least_frame(double factor);
  // The next frame plans a new view whatever its camera (a still is not a refinement of the
  // last still), keeping the buffers.
  void forget_view();
  // The base-lattice points a frame traces whatever the clock says.
  size_t least_lattice(size_t base_rays) const;
  // The look a frame short of time traces its base lattice in: primary + Lambert + shadow
  // (the session's shadows, light and background; no AO, specular or glass).
  const ShadingSettings& coarse_shading() const { return coarse_shading_; }
  // What a new view costs besides tracing (the last planning time, or a guess before the
  // first), for the scheduler's reckoning of when a waiting frame must start.
  int64_t plan_estimate_ns() const { return last_plan_ns_ > 0 ? last_plan_ns_ : 10'000'000; }
  // What a whole plan of a new view with `deadline_ms` and nothing in its way costs, at the
  // scale it would plan at (plan_estimate_ns() before one is known): what a frame holds the
  // cores for before its trace can yield.
  double plan_ns_for(double deadline_ms) const;
  // The feature-buffer scale the last new view planned at: the request's, or coarser (to
  // 1/8) where the last plan's time says planning would take over 35 % of the deadline.
  int plan_scale() const { return costs_.plan_scale; }
  // Forget the progressive state (scene or settings changed outside the request).
  void reset() {
    state_.reset();
    reuse_.clear();
  }
  // The bytes the sample store holds: the last view's kept surfaces and the current view's.
  size_t reuse_bytes() const;
  // The scene-linear image of the last adaptive frame, reconstructed from its samples now
  // (frames write none: they show display codes); empty before one, or after Full and
  // Subsample frames.
  std::optional<ImageRGBf> progressive_image() const;
  float reactive_a00() const { return reactive_a00_.value_or(0.0f); }

 private:
  struct Progressive;  // the queue, samples and cursor of the current still view
  struct TraceRun;     // one frame's trace window and what it traced (frame_stages.h)

  // The stages of an adaptive frame, in the order render() calls them.
  void plan_view(const FrameRequest& req, const TraceContext& ctx, TraceRun& run, FrameStats& st);
  void plan_new_view(const FrameRequest& req, const TraceContext& ctx, const TraceRun& run, FrameStats& st);
  AdaptiveSettings view_settings(const FrameRequest& req, const TraceRun& run);  // the plan's scale and threshold
  void learn_feature_costs(const FramePlan& plan, FeatureStageNs& cost, bool not_worth, FrameStats& st);
  void begin_trace(const FrameRequest& req, TraceRun& run, FrameStats& st);
  void trace_base_lattice_coarse(const FrameRequest& req, TraceRun& run, FrameStats& st);
  void pick_reduced_quality(const FrameRequest& req, TraceRun& run, const FrameStats& st);
  void trace_until_stop(const TraceContext& ctx, TraceRun& run, FrameStats& st);
  void learn_trace_costs(const FrameRequest& req, TraceRun& run, FrameStats& st);
  ImageRGB8 reconstruct_view(const FrameRequest& req, int64_t post, FrameStats& st) const;
  void adapt_reactive_threshold(const FrameRequest& req, const TraceRun& run, RenderedFrame& out);
  // A still view whose every pixel is traced, accumulating samples past the first
  // (frame_accumulate_stage.cpp).
  bool accumulating(const FrameRequest& req, const TraceRun& run) const;
  RenderedFrame accumulate_samples(const FrameRequest& req, const TraceContext& ctx, TraceRun& run, FrameStats& st);
  bool queue_the_rest(bool reactive);  // queues background and reduced pixels once the queue is done
  RenderedFrame render_subsampled(const FrameRequest& req);  // SamplingMode::Subsample
  const PostTraceReserve& reserve_of(const FrameRequest& req) const {
    return costs_.post_trace[encoding_index(req.encoding)];
  }
  // `post_start_ns`: when tracing stopped; `planned_stop_ns`: when it was told to stop. The
  // reserve learns from the earlier of the two, so a trace that overran (a worker preempted
  // inside its chunk) makes the next frames leave room for that as well.
  std::shared_ptr<const VolumeStyle> coarser_volume(float step_factor) const;  // the session's, step x factor
  const ShadingSettings& reduced_shading();
  // The reconstruction with the display transform applied to each row as it is finished,
  // while it is in cache, and no float frame written (12 bytes a pixel of memory traffic;
  // a separate pass read the whole float frame back from memory too).
  ImageRGB8 reconstruct_shown(const SampleSet& samples) const;
  FinishedRow display_rows_into(ImageRGB8& shown) const;  // each finished row's display codes into `shown`
  // `shown`: the displayed image, moved into the frame (null: the display transform of
  // `image`, which then must be there).
  RenderedFrame finish(const FrameRequest& request, const ImageRGBf* image, FrameStats stats, int64_t due_ns,
                       int64_t post_start_ns, int64_t planned_stop_ns, ImageRGB8* shown = nullptr);

  std::shared_ptr<const Scene> scene_;
  std::shared_ptr<const FeatureCache> cache_;
  ShadingSettings shading_;
  std::optional<ShadingSettings> reduced_shading_;  // the per-ray quality knob's lower setting
  bool has_reduced_ = false;         // the lower setting differs (a volume, or AO samples)
  ShadingSettings coarse_shading_;   // the base lattice when there is no time: primary +
                                     // Lambert + shadow, a volume at a quarter of its samples
  Clock clock_;
  SessionOptions options_;
  FrameCosts costs_;  // what this session has learnt (costs()): plans, lines, pixels, reserves
  std::array<size_t, kFrameEncodings> encoded_frames_{};  // frames this session encoded, by encoding
  DisplayTransform display_;
  std::shared_ptr<Progressive> state_;
  RayQueueScratch queue_scratch_;  // the queue's block order and bucket store, between views
  SampleReuse reuse_;              // the last view's surfaces, for the next view (reuse_samples)
  bool reuses(const FrameRequest& req) const;
  std::optional<float> reactive_a00_;
  double full_ns_per_tile_ = 0;  // a full-quality tile's trace on all cores (render_full_in_parts)
  double subsample_ns_per_pixel_ = 0;  // measured cost of a full-quality pixel (subsample mode) ...
  std::array<double, 8> subsample_recent_{};  // ... and of the last frames'
  size_t subsample_next_ = 0;
  // What a reduced-quality pixel costs against a full one, by their rays (AO halved).
  double reduced_cost_share_ = 1.0;
  bool cold_seeded_plan(int scale);  // records `scale` as planned at
  std::set<int> planned_scales_;  // scales this session has planned at (cold the first time)
  int64_t last_plan_ns_ = 0;   // the last new view's planning time (0: none yet)
};

}  // namespace hardline
