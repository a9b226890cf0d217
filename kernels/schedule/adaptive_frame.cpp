#include "schedule/adaptive_frame.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "common/stopwatch.h"
#include "features/volume_isosurface.h"
#include "reconstruct/subsample.h"
#include "sampling/ray_queue.h"
#include "trace/render_full.h"
#include "trace/trace_pixels.h"

namespace hardline {

namespace {
}  // namespace

SamplingMode parse_sampling_mode(const std::string& name) {
  if (name == "full") return SamplingMode::Full;
  if (name == "adaptive") return SamplingMode::Adaptive;
  if (name == "pattern") return SamplingMode::Pattern;
  if (name == "subsample") return SamplingMode::Subsample;
  throw std::invalid_argument("unknown mode '" + name + "' (choose full, adaptive, pattern or subsample)");
}

std::string to_string(SamplingMode mode) {
  switch (mode) {
    case SamplingMode::Full: return "full";
    case SamplingMode::Adaptive: return "adaptive";
    case SamplingMode::Pattern: return "pattern";
    case SamplingMode::Subsample: return "subsample";
  }
  return "full";
}

AdaptiveFrame render_adaptive(const TraceContext& ctx, const Camera& camera, const FeatureCache* cache,
                              const AdaptiveSettings& settings) {
  AdaptiveFrame frame;
  const int w = ctx.width, h = ctx.height;
  if (!(settings.ray_fraction > 0.0f) || settings.ray_fraction > 1.0f)
    throw std::invalid_argument("ray fraction must be in (0, 1], got " + std::to_string(settings.ray_fraction));

  if (settings.mode == SamplingMode::Full) {
    const auto t0 = std::chrono::steady_clock::now();
    frame.rays = render_full(ctx, frame.image);
    frame.trace_ms = ms_since(t0);
    frame.pixels_traced = size_t(w) * size_t(h);
    return frame;
  }
  if (settings.mode == SamplingMode::Subsample) {
    const SubsampleSize low_size = subsample_size(w, h, settings.ray_fraction);
    const int lw = low_size.width, lh = low_size.height;
    const TraceContext low(ctx.scene, camera, ctx.shading, lw, lh);
    ImageRGBf small;
    auto t0 = std::chrono::steady_clock::now();
    frame.rays = render_full(low, small);
    frame.trace_ms = ms_since(t0);
    t0 = std::chrono::steady_clock::now();
    frame.image = upscale_bilinear(small, w, h);
    frame.reconstruct_ms = ms_since(t0);
    frame.pixels_traced = size_t(lw) * size_t(lh);
    return frame;
  }

  FramePlan plan = plan_frame(ctx, camera, cache, settings);
  frame.visible_segments = plan.visible_segments;
  frame.features_ms = plan.features_ms;
  frame.featurebuf_ms = plan.featurebuf_ms;
  frame.queue_ms = plan.queue_ms;
  size_t budget = plan.order.size();
  if (!settings.threshold)
    budget = std::min(budget, size_t(std::llround(double(settings.ray_fraction) * double(w) * double(h))));

  auto t0 = std::chrono::steady_clock::now();
  frame.samples = initial_samples(plan, ctx);
  frame.rays = trace_pixels(ctx, plan.order.data(), budget, frame.samples);
  frame.pixels_traced = budget;
  frame.trace_ms = ms_since(t0);
  frame.featurebuf = std::move(plan.featurebuf);

  t0 = std::chrono::steady_clock::now();
  reconstruct_fractal(frame.samples, frame.image);
  frame.reconstruct_ms = ms_since(t0);
  return frame;
}

FramePlan plan_frame(const TraceContext& ctx, const Camera& camera, const FeatureCache* cache,
                     const AdaptiveSettings& settings, bool background_last, RayQueueScratch* queue_scratch,
                     const std::function<bool(PlanStage)>& out_of_time, size_t eager_rays) {
  FramePlan plan;
  const int w = ctx.width, h = ctx.height;
  // Feature lines and the feature buffer, from one depth buffer at the buffer's resolution.
  auto t0 = std::chrono::steady_clock::now();
  const int scale = settings.featurebuf.scale;
  if (scale < 1) throw std::invalid_argument("feature buffer scale must be >= 1");
  const int bw = (w + scale - 1) / scale, bh = (h + scale - 1) / scale;
  const FeatureTypeMask types = settings.features.enabled();
  auto late = [&](PlanStage next) {
    return out_of_time && (plan.features_skipped = plan.features_skipped || out_of_time(next));
  };
  const bool volume = ctx.scene.data().volume != nullptr;
  const bool lines_wanted = settings.mode == SamplingMode::Adaptive && types != 0;
  // Volume scenes: coverage from the volume's occupied box, depth from its iso-surfaces.
  // Meshes without lines need coverage alone.
  plan.coverage_only = !volume && !settings.keep_depth && (!lines_wanted || late(PlanStage::Coverage));
  DepthBuffer depth = volume               ? volume_depth_buffer(ctx.scene, ctx.shading, cache, camera, bw, bh)
                            : plan.coverage_only ? cast_coverage_buffer(ctx.scene, camera, bw, bh)
                                                 : cast_depth_buffer(ctx.scene, camera, bw, bh);
  plan.depth_ms = ms_since(t0);
  FeatureLines visible;
  if (lines_wanted && !plan.coverage_only && !late(PlanStage::Lines)) {
    if (!cache) throw std::invalid_argument("adaptive mode needs the scene's feature cache");
    FeatureLines lines;
    ViewScratch scratch;
    const auto t_lines = std::chrono::steady_clock::now();
    view_lines(view_lines_cache(*cache, scale), camera.eye, types, scratch, lines);
    plan.lines_ms = ms_since(t_lines);
    if (!late(PlanStage::Visibility)) {
      const auto t_vis = std::chrono::steady_clock::now();
      visible = visible_lines(depth, camera, lines, types, ctx.scene.bounds().radius());
      plan.visibility_ms = ms_since(t_vis);
    }
  }
  plan.visible_segments = visible.segments.size();
  plan.features_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  plan.featurebuf = build_feature_buffer(depth, camera, visible, settings.features, w, h, settings.featurebuf);
  plan.featurebuf_ms = ms_since(t0);

  // Priorities: the budget mode orders the bucketed queue, the threshold mode keeps every
  // ray above zero.
  t0 = std::chrono::steady_clock::now();
  RayQueueInput in;
  in.width = w;
  in.height = h;
  in.p_feat = plan.featurebuf.p_feat.data();
  in.p_feat_scale = plan.featurebuf.scale;
  in.p_feat_width = plan.featurebuf.width;
  in.p_feat_height = plan.featurebuf.height;
  in.level = nullptr;  // the paper's pattern: the queue buckets whole blocks where the buffer allows
  in.map = settings.alpha;
  in.seed = settings.seed;
  in.group_px = settings.queue_group_px >= 0 ? settings.queue_group_px
                                             : (ctx.scene.data().volume ? kVolumeQueueGroup : 0);
  in.background_last = background_last;
  if (settings.threshold) {
    in.map.a00 = -*settings.threshold;
    plan.order = threshold_selection(in);
  } else {
    in.eager_rays = eager_rays;
    RayQueue queue = build_ray_queue(in, queue_scratch);
    plan.order = std::move(queue.pixels);
    plan.bucket_begin = std::move(queue.bucket_begin);
    if (queue.filled < plan.order.size()) plan.queue_filled = queue.filled;
  }
  plan.queue_input = in;
  plan.queue_input.p_feat = nullptr;  // the buffer's, which moves with the plan
  plan.queue_ms = ms_since(t0);
  if (settings.keep_depth) plan.depth = std::move(depth);
  return plan;
}

void complete_queue(FramePlan& plan, RayQueueScratch* queue_scratch) {
  if (plan.queue_filled == SIZE_MAX) return;
  RayQueueInput in = plan.queue_input;
  in.p_feat = plan.featurebuf.p_feat.data();
  complete_ray_queue(in, queue_scratch, plan.order, plan.queue_filled);
  plan.queue_filled = SIZE_MAX;
}

SampleSet initial_samples(const FramePlan& plan, const TraceContext& ctx) {
  SampleSet samples;
  reset_samples(samples, plan, ctx);
  return samples;
}

void reset_samples(SampleSet& samples, const FramePlan& plan, const TraceContext& ctx) {
  // Values are only read where the state says so: the states and the background's colour
  // are all there is to set, in one pass over the feature buffer's cells.
  if (samples.width() != ctx.width || samples.height() != ctx.height) samples = SampleSet(ctx.width, ctx.height);
  const FeatureBuffer& fb = plan.featurebuf;
  if (fb.frame_width != ctx.width || fb.frame_height != ctx.height || fb.p_feat.empty())
    throw std::invalid_argument("reset_samples: the plan's feature buffer is for another frame size");
  const std::vector<int> column = fb.frame_columns();
  const float* bg = &ctx.shading.background.x;
  // A pixel that was background in the last view already holds this colour (most of them,
  // for a moving camera): only its state is written.
  const bool same_background = std::equal(bg, bg + 3, samples.background);
  const int width = ctx.width;
  constexpr int kSpan = 64;  // pixels whose colour check is one vectorised pass
  static_assert(uint8_t(SampleState::Missing) == 0 && uint8_t(SampleState::Background) == 2);
  tbb::parallel_for(tbb::blocked_range<int>(0, ctx.height, 16), [&](const tbb::blocked_range<int>& rows) {
    std::vector<uint8_t> verdict(static_cast<size_t>(width));  // per pixel: Background (2) or Missing (0)
    const float* verdict_of = nullptr;
    for (int y = rows.begin(); y < rows.end(); ++y) {
      const float* p = fb.frame_row(y);
      if (p != verdict_of) {  // the buffer row's verdicts at frame width, once for its `scale` rows
        for (int x = 0; x < width; ++x) verdict[size_t(x)] = p[column[size_t(x)]] < 0.0f ? 2 : 0;
        verdict_of = p;
      }
      uint8_t* state = reinterpret_cast<uint8_t*>(&samples.state[size_t(y) * size_t(width)]);
      // Pixels turning background need the colour; a span without any is one branch-free
      // compare, and the states are then one branch-free copy.
      for (int x0 = 0; x0 < width; x0 += kSpan) {
        const int x1 = std::min(width, x0 + kSpan);
        bool need = !same_background;
        for (int x = x0; x < x1; ++x) need |= verdict[size_t(x)] > state[x];  // 2 > 0 or 1
        if (!need) continue;
        for (int x = x0; x < x1; ++x)
          if (verdict[size_t(x)] == 2 && (!same_background || state[x] != 2)) {
            float* v = samples.values.pixel(x, y);
            v[0] = bg[0]; v[1] = bg[1]; v[2] = bg[2];
          }
      }
      std::memcpy(state, verdict.data(), size_t(width));
    }
  });
  std::copy(bg, bg + 3, samples.background);
}

ImageRGB8 traced_mask_image(const SampleSet& samples) {
  ImageRGB8 img(samples.width(), samples.height());
  const bool reuse = !samples.reused.empty();
  for (int y = 0; y < samples.height(); ++y)
    for (int x = 0; x < samples.width(); ++x) {
      uint8_t* p = img.pixel(x, y);
      const bool reused = reuse && samples.reused[size_t(y) * size_t(samples.width()) + size_t(x)];
      switch (samples.at(x, y)) {
        case SampleState::Traced:
          if (reused) { p[0] = 40; p[1] = 120; p[2] = 255; }
          else { p[0] = p[1] = p[2] = 255; }
          break;
        case SampleState::Background: p[0] = 160; p[1] = 0; p[2] = 0; break;
        case SampleState::Missing: p[0] = p[1] = p[2] = 0; break;
      }
    }
  return img;
}

}  // namespace hardline
