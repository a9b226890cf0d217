// Sample reuse across camera motion (reuse/reproject.h): where reprojected samples land, what
// the occlusion test keeps out, and what the store holds.
#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "features/visibility.h"
#include "reuse/reproject.h"
#include "schedule/frame_session.h"
#include "scene/load_scene.h"
#include "scene/volume.h"
#include "test_support.h"
#include "trace/trace_pixels.h"
#include "trace_scenes.h"

namespace hardline {
namespace {

// A far wall (z = 0) and a near quad in front of it (z = 1.5), both facing the camera at +z.
SceneData wall_and_panel() {
  SceneData data;
  data.source = "test:wall-and-panel";
  data.materials.push_back(Material{});
  Material panel;
  panel.base_color = {0.9f, 0.3f, 0.2f};
  data.materials.push_back(panel);
  data.meshes.push_back(test::quad_z(0.0f, 2.0f, 0));
  data.meshes.push_back(test::quad_z(1.5f, 0.4f, 1));
  return data;
}

ShadingSettings flat_look() {
  ShadingSettings s = shading_preset(ShadingPreset::SciVis);
  s.ao_samples = 0;
  s.shadows = true;
  s.specular = false;
  return s;
}

// Every pixel of the frame as the samples' states say: all missing (no background).
void clear_states(SampleSet& samples) {
  std::fill(samples.state.begin(), samples.state.end(), SampleState::Missing);
}

TEST(SampleReuse, AKeptSampleLandsOnThePixelItsPointProjectsTo) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 32));
  Camera cam;  // at the origin looking down -z, 90 degrees: x/-z and y/-z map straight to the frame
  cam.eye = {0.0f, 0.0f, 0.0f};
  cam.target = {0.0f, 0.0f, -1.0f};
  cam.vfov_deg = 90.0f;
  const TraceContext ctx(*scene, cam, flat_look(), 64, 64);
  SampleSet samples(64, 64);
  samples.keep_surfaces();
  SurfaceSample s;
  s.position = {0.5f, 0.25f, -2.0f};  // (0.25, 0.125) on the plane at distance 1
  s.normal = s.geometric = pack_unit_vector({0.0f, 0.0f, 1.0f});
  pack_diffuse({0.25f, 0.5f, 0.75f}, s.diffuse);
  s.flags = SurfaceSample::kReusable;
  samples.surfaces[size_t(3) * 64 + 5] = s;  // kept at some pixel of the last view
  samples.state[size_t(3) * 64 + 5] = SampleState::Traced;
  SampleReuse reuse;
  reuse.keep_last_view(samples);
  clear_states(samples);
  const ReuseStats st = reuse.reproject(ctx, DepthBuffer{}, 1, samples);
  EXPECT_EQ(st.kept, 1u);
  EXPECT_EQ(st.reused, 1u);
  // x = 32 + 0.25 * 32 = 40, y = 32 - 0.125 * 32 = 28.
  EXPECT_EQ(samples.at(40, 28), SampleState::Traced);
  EXPECT_EQ(samples.reused[size_t(28) * 64 + 40], 1);
  EXPECT_FLOAT_EQ(samples.values.pixel(40, 28)[1], 0.5f);
  EXPECT_EQ(samples.reused_count(), 1u);
  EXPECT_EQ(reuse.points(), 1u);
  // Seen from behind (the camera turned round, the point now behind its back face): dropped.
  reuse.keep_last_view(samples);
  clear_states(samples);
  Camera behind = cam;
  behind.eye = {0.0f, 0.0f, -4.0f};
  behind.target = {0.0f, 0.0f, 0.0f};
  EXPECT_EQ(reuse.reproject(TraceContext(*scene, behind, flat_look(), 64, 64), DepthBuffer{}, 1, samples).reused, 0u);
  EXPECT_EQ(reuse.points(), 0u) << "a point the camera sees from behind leaves the store";
}

// The wall's samples from the first view, behind the panel in the second, must not show
// through the gaps between the panel's own samples: the plan's depth pass sees the panel
// there, and next to its edges (where the pass's cells see both) the panel's samples do.
TEST(SampleReuse, AnOccludedSampleNeverFillsAPixelOfItsOccluder) {
  EmbreeDevice device;
  auto scene = Scene::build(device, wall_and_panel());
  const int w = 96, h = 96;
  Camera a;
  a.eye = {0.0f, 0.0f, 5.0f};
  a.vfov_deg = 50.0f;
  Camera b = a;
  b.eye = {0.9f, 0.2f, 5.0f};  // sideways: the panel moves over wall the first view saw
  b.target = {0.9f, 0.2f, 0.0f};
  const ShadingSettings look = flat_look();
  const TraceContext ctx_a(*scene, a, look, w, h), ctx_b(*scene, b, look, w, h);
  // The depth each pixel of the second view really sees.
  const DepthBuffer truth = cast_depth_buffer(*scene, b, w, h);
  const float panel_depth = 5.0f - 1.5f;
  for (const bool depth_test : {false, true}) {
    SampleSet samples(w, h);
    samples.keep_surfaces();
    std::vector<uint32_t> sparse;  // one pixel in three of the first view, so the panel's samples have gaps
    for (uint32_t p = 0; p < uint32_t(w * h); ++p)
      if ((p % uint32_t(w) + p / uint32_t(w)) % 3 == 0) sparse.push_back(p);
    trace_pixels(ctx_a, sparse.data(), sparse.size(), samples);
    SampleReuse reuse;
    reuse.keep_last_view(samples);
    clear_states(samples);
    const int scale = 2;
    const DepthBuffer coverage = depth_test ? cast_depth_buffer(*scene, b, w / scale, h / scale) : DepthBuffer{};
    ReuseOptions options;
    if (!depth_test) options.neighbour_gap = 1e30f;  // no test at all
    const ReuseStats st = reuse.reproject(ctx_b, coverage, scale, samples, options);
    EXPECT_GT(st.reused, sparse.size() / 2);
    size_t leaks = 0, inside = 0;
    for (int y = 1; y + 1 < h; ++y)
      for (int x = 1; x + 1 < w; ++x) {
        bool panel_all_round = true;
        for (int j = -1; j <= 1; ++j)
          for (int i = -1; i <= 1; ++i) panel_all_round &= std::abs(truth.at(x + i, y + j) - panel_depth) < 0.05f;
        if (!panel_all_round) continue;
        ++inside;
        const size_t p = size_t(y) * size_t(w) + size_t(x);
        // A wall sample on the panel: the wall is grey, the panel red (green a third of red).
        const float* v = samples.values.pixel(x, y);
        if (samples.reused[p] && v[1] > 0.6f * v[0]) ++leaks;
      }
    ASSERT_GT(inside, 100u);
    if (depth_test) {
      EXPECT_EQ(leaks, 0u) << "occluded wall samples shown on the panel";
      EXPECT_GT(st.occluded, 0u);
    } else {
      EXPECT_GT(leaks, 0u) << "without the depth test the wall shows through (the test sees the failure)";
    }
  }
}

// The diffuse part kept and the highlight evaluated again add up to what was traced: seen
// from the same camera, every reusable sample shows its own colour (to half precision).
TEST(SampleReuse, ASampleSeenAgainFromItsOwnViewShowsItsTracedColour) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));  // a shiny knot, a ground, glass
  const int w = 96, h = 72;
  const Camera cam = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  ShadingSettings look = shading_preset(ShadingPreset::SciVis);
  look.ao_samples = 4;
  const TraceContext ctx(*scene, cam, look, w, h);
  std::vector<uint32_t> all(size_t(w) * size_t(h));
  for (uint32_t i = 0; i < all.size(); ++i) all[i] = i;
  SampleSet samples(w, h);
  samples.keep_surfaces();
  trace_pixels(ctx, all.data(), all.size(), samples);
  const ImageRGBf traced = samples.values;
  size_t reusable = 0, highlit = 0;
  for (size_t p = 0; p < all.size(); ++p) {
    reusable += samples.surfaces[p].reusable();
    const Highlights hl(ctx);
    highlit += samples.surfaces[p].reusable() && hl.radiance(samples.surfaces[p]) != unpack_diffuse(samples.surfaces[p].diffuse);
  }
  ASSERT_GT(reusable, all.size() / 3);
  EXPECT_GT(highlit, 20u) << "the knot's highlight is part of the test";
  SampleReuse reuse;
  reuse.keep_last_view(samples);
  clear_states(samples);
  const ReuseStats st = reuse.reproject(ctx, DepthBuffer{}, 1, samples);
  EXPECT_GT(st.reused, reusable * 9 / 10);
  for (size_t p = 0; p < all.size(); ++p) {
    if (!samples.reused[p]) continue;
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(samples.values.rgb[p * 3 + size_t(c)], traced.rgb[p * 3 + size_t(c)], 2e-3f * (1.0f + traced.rgb[p * 3 + size_t(c)]))
          << "pixel " << p;
  }
}

TEST(SampleReuse, ReprojectionIsTheSameAtAnyThreadCount) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  const int w = 128, h = 96;
  const Camera a = orbit_camera(scene->bounds(), Orbit{20.0f, 15.0f, 2.0f});
  const Camera b = orbit_camera(scene->bounds(), Orbit{24.0f, 17.0f, 2.0f});
  ShadingSettings look = shading_preset(ShadingPreset::SciVis);
  look.ao_samples = 2;
  std::vector<uint32_t> all(size_t(w) * size_t(h));
  for (uint32_t i = 0; i < all.size(); ++i) all[i] = i;
  std::vector<SampleSet> results;
  for (int threads : {1, 2, 4}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
    SampleSet samples(w, h);
    samples.keep_surfaces();
    trace_pixels(TraceContext(*scene, a, look, w, h), all.data(), all.size(), samples);
    SampleReuse reuse;
    reuse.keep_last_view(samples);
    clear_states(samples);
    reuse.reproject(TraceContext(*scene, b, look, w, h), cast_depth_buffer(*scene, b, w / 2, h / 2), 2, samples);
    results.push_back(std::move(samples));
  }
  for (size_t i = 1; i < results.size(); ++i) {
    EXPECT_TRUE(results[i].state == results[0].state);
    EXPECT_TRUE(results[i].reused == results[0].reused);
    EXPECT_TRUE(results[i].values.rgb == results[0].values.rgb);
  }
  EXPECT_GT(results[0].reused_count(), size_t(w * h) / 4);
}

FrameRequest orbit_request(const Scene& scene, float azimuth, int w, int h) {
  FrameRequest req;
  req.width = w;
  req.height = h;
  req.mode = SamplingMode::Pattern;  // no feature cache needed
  req.encoding = ImageFormat::Png;
  req.deadline_ms = 30.0;
  req.camera = orbit_camera(scene.bounds(), Orbit{azimuth, 20.0f, 2.0f});
  return req;
}

// A session keeps what it traced and the next view starts from it, at another size too; a
// reset or a volume scene starts from nothing; the store stays within its bound along a long
// random path.
TEST(SampleReuse, ASessionReusesAcrossViewsWithinItsBound) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  ShadingSettings look = shading_preset(ShadingPreset::SciVis);
  look.ao_samples = 2;
  test::SteppingClock clock(100'000);  // 0.1 ms a reading: no frame here need be on time
  SessionOptions opt;
  opt.reuse_samples = true;
  FrameSession session(scene, nullptr, look, clock.source(), opt);
  const int w = 160, h = 120;
  FrameRequest req = orbit_request(*scene, 10.0f, w, h);
  req.max_rays = 2000;
  req.arrival_ns = clock.t.load();
  RenderedFrame f = session.render(req);
  EXPECT_EQ(f.stats.reused_pixels, 0u) << "nothing kept before the first view";
  req = orbit_request(*scene, 11.0f, w, h);
  req.max_rays = 2000;
  req.arrival_ns = clock.t.load();
  f = session.render(req);
  EXPECT_GT(f.stats.reused_pixels, 1000u) << "the last view's samples, a degree away";
  EXPECT_LE(f.stats.rays_this_frame, 2000u);
  // The mask view shows reused pixels in their own colour.
  req.view = FrameView::Mask;
  req.arrival_ns = clock.t.load();
  f = session.render(req);
  size_t blue = 0;
  for (size_t i = 0; i < f.display.rgb.size(); i += 3) blue += f.display.rgb[i] == 40 && f.display.rgb[i + 2] == 255;
  EXPECT_EQ(blue, f.stats.reused_pixels);
  req.view = FrameView::Color;
  // Another size: the kept points are world points, shown at the new size too.
  FrameRequest other = orbit_request(*scene, 12.0f, w / 2, h / 2);
  other.max_rays = 500;  // not so many that the frame traces its reused pixels again
  other.arrival_ns = clock.t.load();
  EXPECT_GT(session.render(other).stats.reused_pixels, 500u);
  session.reset();
  other.camera = orbit_camera(scene->bounds(), Orbit{13.0f, 20.0f, 2.0f});
  other.arrival_ns = clock.t.load();
  EXPECT_EQ(session.render(other).stats.reused_pixels, 0u) << "a reset forgets the kept view";
  // A long random path: the store holds the two views' surfaces and the z-buffer, no more.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> az(0.0f, 360.0f), el(-30.0f, 60.0f);
  size_t most = 0;
  for (int i = 0; i < 40; ++i) {
    req.camera = orbit_camera(scene->bounds(), Orbit{az(rng), el(rng), 2.0f});
    req.arrival_ns = clock.t.load();
    session.render(req);
    most = std::max(most, session.reuse_bytes());
  }
  const size_t pixels = size_t(w) * size_t(h);
  // 64 MB for a 1024x768 session: 85 bytes a pixel.
  EXPECT_LE(most, pixels * 85);
  EXPECT_GT(most, pixels * sizeof(SurfaceSample)) << "the frame's surfaces and the store's points";
}

TEST(SampleReuse, AVolumeSceneReusesNothing) {
  EmbreeDevice device;
  auto ball = std::make_shared<VolumeData>();  // a ball of density 1 in 16^3 samples
  ball->name = "ball";
  ball->dims = glm::ivec3(16);
  ball->values.resize(16 * 16 * 16);
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 0; i < 16; ++i)
        ball->values[ball->index(i, j, k)] = glm::length(glm::vec3(i, j, k) - glm::vec3(7.5f)) < 6.0f ? 1.0f : 0.0f;
  ball->linear = glm::mat3(1.0f);
  finish_volume(*ball);
  SceneData data;
  data.source = "test:ball";
  data.volume = std::move(ball);
  validate_and_complete(data, LoadOptions{});
  auto scene = Scene::build(device, std::move(data));
  test::SteppingClock clock(100'000);  // 0.1 ms a reading: no frame here need be on time
  SessionOptions opt;
  opt.reuse_samples = true;
  FrameSession session(scene, nullptr, shading_preset(ShadingPreset::SciVis), clock.source(), opt);
  for (float az : {10.0f, 11.0f}) {
    FrameRequest req = orbit_request(*scene, az, 64, 48);
    req.max_rays = 500;
    req.arrival_ns = clock.t.load();
    EXPECT_EQ(session.render(req).stats.reused_pixels, 0u);
  }
  EXPECT_EQ(session.reuse_bytes(), 0u);
}

}  // namespace
}  // namespace hardline
