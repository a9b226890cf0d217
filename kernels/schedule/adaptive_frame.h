#pragma once
// One adaptive frame, stage after stage (docs/design.md "One frame, end to end"): visible
// feature lines -> feature buffer -> ray priorities -> trace -> reconstruct. Also the two
// baselines at the same ray budget: the pattern alone, and regular subsampling.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "featurebuf/feature_buffer.h"
#include "features/view_independent.h"
#include "reconstruct/fractal_reconstruct.h"
#include "sampling/fractal_pattern.h"
#include "sampling/priority.h"
#include "sampling/ray_queue.h"
#include "trace/trace_context.h"

namespace hardline {

enum class SamplingMode {
  Full,       // every pixel traced
  Adaptive,   // feature buffer + pattern priorities (the paper's method)
  Pattern,    // the same budget on the pattern alone (p_feat = 0 on every object pixel)
  Subsample,  // regular subsampling at the same budget, bilinear upscale
};
SamplingMode parse_sampling_mode(const std::string& name);  // throws std::invalid_argument
std::string to_string(SamplingMode mode);

struct AdaptiveSettings {
  SamplingMode mode = SamplingMode::Adaptive;
  float ray_fraction = 0.1f;        // budget mode: rays as a share of the frame's pixels
  std::optional<float> threshold;   // threshold mode instead of a budget: a00 = -threshold
  PriorityMap alpha;
  FeaturePriorities features;
  FeatureBufferOptions featurebuf;
  uint32_t seed = 1;                // in-bucket order of the ray queue
  // The queue's shuffled groups (RayQueueInput::group_px); -1: kVolumeQueueGroup on a volume
  // scene, single blocks on a mesh.
  int queue_group_px = -1;
  // The plan keeps its depth pass (FramePlan::depth) and never casts coverage alone, which has
  // no depths: sample reuse tests reprojected samples for occlusion against it.
  bool keep_depth = false;
};

struct AdaptiveFrame {
  ImageRGBf image;          // scene-linear, every pixel
  SampleSet samples;        // what was traced (not for Subsample)
  FeatureBuffer featurebuf; // empty for Full and Subsample
  RayCounters rays;
  size_t pixels_traced = 0;
  size_t visible_segments = 0;
  double features_ms = 0, featurebuf_ms = 0, queue_ms = 0, trace_ms = 0, reconstruct_ms = 0;
};

// The part of an adaptive frame before tracing: lines, feature buffer, ray order.
struct FramePlan {
  FeatureBuffer featurebuf;       // p_feat per cell; the queue and the samples read it directly
  std::vector<uint32_t> order;    // pixels to trace, in order (the queue, or the threshold set)
  std::vector<uint32_t> bucket_begin;  // the queue's buckets (empty in threshold mode)
  // Planned with eager_rays, order[queue_filled, bucket_begin.back()) is not written yet:
  // tracing stops at queue_filled until complete_queue(). SIZE_MAX: the queue is whole.
  size_t queue_filled = SIZE_MAX;
  RayQueueInput queue_input;      // what the queue was built from (p_feat: featurebuf's, set at use)
  DepthBuffer depth;              // the coverage pass, at the feature buffer's size (AdaptiveSettings::keep_depth)
  size_t visible_segments = 0;
  bool features_skipped = false;  // out of time: planned from coverage alone
  bool coverage_only = false;     // cast by occlusion rays (no lines were to be drawn): no depth
  double features_ms = 0, featurebuf_ms = 0, queue_ms = 0;
  double depth_ms = 0, lines_ms = 0, visibility_ms = 0;  // the parts of features_ms
};
// For Adaptive and Pattern. `background_last` queues background pixels at the very end.
// `queue_scratch` may be given when the caller keeps the queue's between views (the block
// order and, where needed, the pattern's levels are the same for every view of a size).
// `out_of_time`, if set, is asked before the lines and before their visibility, with the
// stage about to start: once it says so, the view is planned from coverage alone (the
// pattern's order on the object, as SamplingMode::Pattern), since those stages only refine
// the order and the frame has no time for them. On a mesh it is asked first before the
// depth pass (Coverage, the lines' and the depth's time still ahead): a view that goes
// without lines from the start casts its coverage with occlusion rays, which cost less.
enum class PlanStage { Coverage, Lines, Visibility };
// `eager_rays`: write only the queue's buckets that hold that many rays (RayQueueInput).
FramePlan plan_frame(const TraceContext& ctx, const Camera& camera, const FeatureCache* cache,
                     const AdaptiveSettings& settings, bool background_last = false,
                     RayQueueScratch* queue_scratch = nullptr,
                     const std::function<bool(PlanStage next)>& out_of_time = {}, size_t eager_rays = SIZE_MAX);
// Writes the rest of a queue planned with eager_rays (nothing when it is whole).
void complete_queue(FramePlan& plan, RayQueueScratch* queue_scratch);
// The sample set before tracing: background pixels known, everything else missing.
SampleSet initial_samples(const FramePlan& plan, const TraceContext& ctx);
// The same into `samples`, reusing its storage when it has the frame's size.
void reset_samples(SampleSet& samples, const FramePlan& plan, const TraceContext& ctx);

// `cache` may be null for modes that need no lines (Full, Pattern, Subsample).
AdaptiveFrame render_adaptive(const TraceContext& ctx, const Camera& camera, const FeatureCache* cache,
                              const AdaptiveSettings& settings);

// The traced-pixel mask for a person to look at: traced in this view white, reused from an
// earlier view blue, background red, reconstructed black.
ImageRGB8 traced_mask_image(const SampleSet& samples);

}  // namespace hardline
