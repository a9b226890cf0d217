// The adaptive frame pipeline end to end on analytic scenes.
#include <algorithm>
#include <array>
#include <cmath>

#include <gtest/gtest.h>

#include "features/view_independent.h"
#include "reconstruct/subsample.h"
#include "schedule/adaptive_frame.h"
#include "trace/render_full.h"
#include "trace_scenes.h"

namespace hardline {
namespace {

struct AdaptiveFixture : testing::Test {
  EmbreeDevice device;
  std::shared_ptr<const Scene> scene = Scene::build(device, test::single_sphere_scene(1.0f, 96));
  Camera camera = orbit_camera(scene->bounds(), Orbit{10.0f, 15.0f, 3.0f});
  ShadingSettings shading = shading_preset(ShadingPreset::Fast);
};

TEST_F(AdaptiveFixture, BackgroundPixelsAreNeverTracedAndTheBudgetIsKept) {
  const int w = 160, h = 120;
  const TraceContext ctx(*scene, camera, shading, w, h);
  AdaptiveSettings s;
  s.mode = SamplingMode::Pattern;
  s.ray_fraction = 0.05f;
  const AdaptiveFrame f = render_adaptive(ctx, camera, nullptr, s);
  const size_t traced = size_t(std::count(f.samples.state.begin(), f.samples.state.end(), SampleState::Traced));
  EXPECT_EQ(traced, f.pixels_traced);
  EXPECT_EQ(traced, size_t(std::llround(0.05 * w * h)));
  const std::vector<float> p_feat = f.featurebuf.frame_p_feat();
  size_t background = 0;
  for (size_t i = 0; i < p_feat.size(); ++i) {
    if (p_feat[i] < 0.0f) {
      ++background;
      EXPECT_EQ(f.samples.state[i], SampleState::Background) << "pixel " << i;
    }
  }
  EXPECT_GT(background, size_t(w * h / 4));  // the sphere leaves plenty of background
  EXPECT_EQ(f.rays.primary, traced);
  for (float v : f.image.rgb) ASSERT_TRUE(std::isfinite(v));
}

TEST_F(AdaptiveFixture, AdaptiveSpendsRaysOnTheContourFirst) {
  const int w = 160, h = 120;
  const TraceContext ctx(*scene, camera, shading, w, h);
  const FeatureCache cache = build_feature_cache(scene->data());
  AdaptiveSettings s;
  s.mode = SamplingMode::Adaptive;
  s.ray_fraction = 0.06f;
  s.features = parse_feature_priorities("contours=1,silhouettes=1,suggestive=0,highlights=0,ridges=0,valleys=0");
  const AdaptiveFrame f = render_adaptive(ctx, camera, &cache, s);
  ASSERT_GT(f.visible_segments, 0u);
  // Traced pixels concentrate where p_feat is high: the mean p_feat of traced object pixels
  // is well above that of the object as a whole.
  const std::vector<float> p_feat = f.featurebuf.frame_p_feat();
  double traced_sum = 0, all_sum = 0;
  size_t traced_n = 0, all_n = 0;
  for (size_t i = 0; i < p_feat.size(); ++i) {
    if (p_feat[i] < 0.0f) continue;
    all_sum += p_feat[i];
    ++all_n;
    if (f.samples.state[i] == SampleState::Traced) {
      traced_sum += p_feat[i];
      ++traced_n;
    }
  }
  ASSERT_GT(traced_n, 0u);
  EXPECT_GT(traced_sum / double(traced_n), 2.0 * all_sum / double(all_n));
}

// A plan out of time skips the lines (or, after them, their visibility) and orders the view
// from coverage alone: the pattern mode's queue. With time, the lines shape the order. Out
// of time before the depth pass, it casts coverage alone (occlusion rays), the same
// coverage as the depth pass gives: the same queue whichever stage it stopped at.
TEST_F(AdaptiveFixture, APlanOutOfTimeOrdersTheViewFromCoverageAlone) {
  const int w = 160, h = 120;
  const TraceContext ctx(*scene, camera, shading, w, h);
  const FeatureCache cache = build_feature_cache(scene->data());
  AdaptiveSettings s;
  s.mode = SamplingMode::Pattern;
  const FramePlan pattern = plan_frame(ctx, camera, &cache, s);
  EXPECT_TRUE(pattern.coverage_only) << "the pattern alone needs no depth";
  s.mode = SamplingMode::Adaptive;
  const FramePlan on_time = plan_frame(ctx, camera, &cache, s, false, nullptr, [](PlanStage) { return false; });
  EXPECT_FALSE(on_time.features_skipped);
  EXPECT_FALSE(on_time.coverage_only);
  EXPECT_GT(on_time.visible_segments, 0u);
  EXPECT_NE(on_time.order, pattern.order);
  std::vector<PlanStage> asked;
  const FramePlan late = plan_frame(ctx, camera, &cache, s, false, nullptr, [&](PlanStage next) {
    asked.push_back(next);
    return true;
  });
  EXPECT_TRUE(late.features_skipped);
  EXPECT_TRUE(late.coverage_only);
  EXPECT_EQ(asked, std::vector<PlanStage>{PlanStage::Coverage}) << "out of time before the depth pass: asked once";
  EXPECT_EQ(late.visible_segments, 0u);
  EXPECT_EQ(late.order, pattern.order);
  EXPECT_EQ(late.bucket_begin, pattern.bucket_begin);
  asked.clear();
  const FramePlan after_depth = plan_frame(ctx, camera, &cache, s, false, nullptr, [&](PlanStage next) {
    asked.push_back(next);
    return next == PlanStage::Lines;
  });
  EXPECT_TRUE(after_depth.features_skipped);
  EXPECT_FALSE(after_depth.coverage_only);
  EXPECT_EQ(asked, (std::vector<PlanStage>{PlanStage::Coverage, PlanStage::Lines}));
  EXPECT_EQ(after_depth.order, pattern.order) << "the depth pass's coverage is the occlusion rays'";
  EXPECT_EQ(after_depth.featurebuf.p_feat, pattern.featurebuf.p_feat);
  asked.clear();
  const FramePlan after_lines = plan_frame(ctx, camera, &cache, s, false, nullptr, [&](PlanStage next) {
    asked.push_back(next);
    return next == PlanStage::Visibility;
  });
  EXPECT_TRUE(after_lines.features_skipped);
  EXPECT_EQ(asked, (std::vector<PlanStage>{PlanStage::Coverage, PlanStage::Lines, PlanStage::Visibility}))
      << "in time for the lines, not for their visibility";
  EXPECT_EQ(after_lines.order, pattern.order);
}

// A plan with eager_rays holds back the queue's later buckets until complete_queue(); a
// threshold plan (no buckets) is always whole, so rays queued after it are traced.
TEST_F(AdaptiveFixture, AnEagerPlanIsCompletedToTheWholeQueueAndAThresholdPlanIsWhole) {
  const int w = 160, h = 120;
  const TraceContext ctx(*scene, camera, shading, w, h);
  AdaptiveSettings s;
  s.mode = SamplingMode::Pattern;
  const FramePlan whole = plan_frame(ctx, camera, nullptr, s);
  EXPECT_EQ(whole.queue_filled, SIZE_MAX);
  RayQueueScratch scratch;
  FramePlan eager = plan_frame(ctx, camera, nullptr, s, false, &scratch, {}, 50);
  ASSERT_LT(eager.queue_filled, eager.order.size());
  EXPECT_GE(eager.queue_filled, size_t(eager.bucket_begin[1]));
  complete_queue(eager, &scratch);
  EXPECT_EQ(eager.queue_filled, SIZE_MAX);
  EXPECT_EQ(eager.order, whole.order);
  s.threshold = 0.5f;
  const FramePlan threshold = plan_frame(ctx, camera, nullptr, s, false, &scratch, {}, 50);
  EXPECT_TRUE(threshold.bucket_begin.empty());
  EXPECT_EQ(threshold.queue_filled, SIZE_MAX);
}

TEST_F(AdaptiveFixture, FullModeIsTheFullRenderAndSubsampleUsesTheBudget) {
  const TraceContext ctx(*scene, camera, shading, 64, 48);
  AdaptiveSettings s;
  s.mode = SamplingMode::Full;
  const AdaptiveFrame full = render_adaptive(ctx, camera, nullptr, s);
  ImageRGBf ref;
  render_full(ctx, ref);
  EXPECT_TRUE(full.image.rgb == ref.rgb);
  s.mode = SamplingMode::Subsample;
  s.ray_fraction = 0.25f;
  const AdaptiveFrame sub = render_adaptive(ctx, camera, nullptr, s);
  EXPECT_EQ(subsample_size(64, 48, 0.25).width, 32);
  EXPECT_EQ(sub.pixels_traced, size_t(32 * 24));
  const SubsampleSize tenth = subsample_size(1024, 768, 0.1);  // a real k: the same budget
  EXPECT_NEAR(double(tenth.width) * tenth.height / (1024.0 * 768.0), 0.1, 0.002);
  EXPECT_EQ(sub.image.width, 64);
}

// Resetting the samples for a new view writes the background colour only where it is not
// already held; every Background pixel still holds it afterwards, whatever it held before
// (a traced colour, another background).
TEST_F(AdaptiveFixture, ResetSamplesLeavesTheBackgroundColourInEveryBackgroundPixel) {
  const int w = 64, h = 48;
  SampleSet samples;
  ShadingSettings look = shading;
  auto plan_with_stripe = [&](int x0) {  // background left of column x0, object to its right
    FramePlan plan;
    FeatureBuffer& fb = plan.featurebuf;
    fb.width = w / 2, fb.height = h / 2, fb.frame_width = w, fb.frame_height = h, fb.scale = 2;
    fb.p_feat.assign(size_t(fb.width) * size_t(fb.height), 0.0f);
    for (int y = 0; y < fb.height; ++y)
      for (int x = 0; x < x0 / 2; ++x) fb.p_feat[size_t(y) * size_t(fb.width) + size_t(x)] = -1.0f;
    return plan;
  };
  auto check = [&](int x0, const char* what) {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        ASSERT_EQ(samples.at(x, y), x < x0 ? SampleState::Background : SampleState::Missing) << what;
        if (x < x0) {
          for (int c = 0; c < 3; ++c) ASSERT_EQ(samples.values.pixel(x, y)[c], (&look.background.x)[c]) << what;
        }
      }
  };
  reset_samples(samples, plan_with_stripe(32), TraceContext(*scene, camera, look, w, h));
  check(32, "first view");
  const float red[3] = {1.0f, 0.0f, 0.0f};
  for (int y = 0; y < h; ++y) samples.set(40, y, red, SampleState::Traced);  // traced, background next
  reset_samples(samples, plan_with_stripe(48), TraceContext(*scene, camera, look, w, h));
  check(48, "wider background over traced pixels");
  look.background = glm::vec3(0.2f, 0.3f, 0.4f);
  reset_samples(samples, plan_with_stripe(16), TraceContext(*scene, camera, look, w, h));
  check(16, "another background colour");
}

// The reset reads the buffer a cell's run at a time; each pixel still gets its nearest
// cell's verdict, also on a ragged edge and a buffer narrower than the frame over the scale
// (whose last cell takes the rest of the row, as FeatureBuffer::frame_columns).
TEST_F(AdaptiveFixture, ResetSamplesFollowsEachPixelsCellOnRaggedEdges) {
  for (const auto [w, h, scale, cells_x] : {std::array{67, 45, 4, 17}, std::array{67, 45, 4, 15}, std::array{64, 48, 8, 8}}) {
    FramePlan plan;
    FeatureBuffer& fb = plan.featurebuf;
    fb.width = cells_x, fb.height = (h + scale - 1) / scale, fb.frame_width = w, fb.frame_height = h, fb.scale = scale;
    fb.p_feat.resize(size_t(fb.width) * size_t(fb.height));
    for (size_t i = 0; i < fb.p_feat.size(); ++i) fb.p_feat[i] = (i * 2654435761u) % 7 < 3 ? -1.0f : 0.5f;
    SampleSet samples;
    reset_samples(samples, plan, TraceContext(*scene, camera, shading, w, h));
    const std::vector<int> column = fb.frame_columns();
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const bool background = fb.frame_row(y)[column[size_t(x)]] < 0.0f;
        ASSERT_EQ(samples.at(x, y), background ? SampleState::Background : SampleState::Missing)
            << w << "x" << h << " at 1/" << scale << " over " << cells_x << " cells: pixel " << x << "," << y;
      }
  }
}

// Into a reused buffer, each finished row shown once with the values the frame gets.
TEST(Subsample, UpscaleIntoABufferShowsEachRowOnce) {
  ImageRGBf low(13, 7);
  for (size_t i = 0; i < low.rgb.size(); ++i) low.rgb[i] = float((i * 2654435761u) % 1000) / 1000.0f;
  const ImageRGBf want = upscale_bilinear(low, 100, 61);
  ImageRGBf out(100, 61);
  std::vector<int> seen(61, 0);
  std::vector<float> copy(want.rgb.size());
  upscale_bilinear(low, 100, 61, out, [&](int y, const float* row) {
    ++seen[size_t(y)];  // each row is its own element: no two calls share one
    std::copy(row, row + 300, copy.begin() + std::ptrdiff_t(y) * 300);
  });
  EXPECT_TRUE(out.rgb == want.rgb);
  EXPECT_TRUE(copy == want.rgb);
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), 61);
  EXPECT_THROW(upscale_bilinear(low, 0, 10, out), std::invalid_argument);
  // Rows only, no frame written (a colour frame's baseline): the same rows, each once.
  std::fill(seen.begin(), seen.end(), 0);
  std::fill(copy.begin(), copy.end(), -1.0f);
  upscale_bilinear_rows(low, 100, 61, [&](int y, const float* row) {
    ++seen[size_t(y)];
    std::copy(row, row + 300, copy.begin() + std::ptrdiff_t(y) * 300);
  });
  EXPECT_TRUE(copy == want.rgb);
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), 61);
  EXPECT_THROW(upscale_bilinear_rows(low, 100, 61, {}), std::invalid_argument);
}

TEST(Subsample, BilinearUpscaleOfAConstantAndOfARamp) {
  ImageRGBf low(4, 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) low.pixel(x, y)[0] = float(x);
  const ImageRGBf up = upscale_bilinear(low, 8, 8);
  // Interior pixel centres map linearly: x_up = 2 x_low + 0.5.
  EXPECT_NEAR(up.pixel(3, 3)[0], 1.25f, 1e-6f);
  EXPECT_NEAR(up.pixel(4, 5)[0], 1.75f, 1e-6f);
  EXPECT_FLOAT_EQ(up.pixel(0, 0)[0], 0.0f);  // edges clamp
  EXPECT_THROW(subsample_size(8, 8, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace hardline
