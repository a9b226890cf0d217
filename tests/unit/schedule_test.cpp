// Deadline scheduling with injected clocks: nothing here measures real time.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <functional>
#include <future>
#include <limits>
#include <mutex>
#include <optional>
#include <thread>

#include <gtest/gtest.h>

#include "color/display_transform.h"
#include "schedule/frame_scheduler.h"
#include "schedule/still_queue.h"
#include "features/view_independent.h"
#include "reconstruct/sample_set.h"
#include "schedule/deadline_trace.h"
#include "schedule/feature_cost_book.h"
#include "schedule/frame_session.h"
#include "schedule/post_trace_reserve.h"
#include "scene/load_scene.h"
#include "trace/render_full.h"
#include "trace/trace_pixels.h"
#include "test_support.h"
#include "trace_scenes.h"

namespace hardline {
namespace {

size_t traced_count(const SampleSet& s) {
  return size_t(std::count(s.state.begin(), s.state.end(), SampleState::Traced));
}

struct SphereFixture : testing::Test {
  EmbreeDevice device;
  std::shared_ptr<const Scene> scene = Scene::build(device, test::single_sphere_scene(1.0f, 64));
  Camera camera = orbit_camera(scene->bounds(), Orbit{20.0f, 10.0f, 2.0f});
};

TEST_F(SphereFixture, TracingStopsClaimingOnceTheBudgetIsSpent) {
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 64, 64);
  std::vector<uint32_t> order(64 * 64);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = (i * 2654435761u) % uint32_t(order.size());
  std::sort(order.begin(), order.end());
  order.erase(std::unique(order.begin(), order.end()), order.end());
  for (int workers : {1, 2, 4}) {
    SampleSet samples(64, 64);
    // Time is the number of rays traced so far: one nanosecond per ray.
    const Clock clock = [&] { return int64_t(traced_count(samples)); };
    DeadlineTraceOptions opt;
    opt.chunk = 32;
    opt.workers = workers;
    const int64_t budget = 1000;
    const DeadlineTraceResult r = trace_until(ctx, order.data(), 0, order.size(), samples, clock, budget, opt);
    EXPECT_GE(r.end, size_t(budget)) << "workers keep claiming until the budget is spent";
    EXPECT_LE(r.end, size_t(budget) + size_t(workers) * opt.chunk) << "overshoot is at most one chunk per worker";
    EXPECT_EQ(traced_count(samples), r.end);
    // In order: exactly the front of the queue is traced.
    for (size_t i = 0; i < order.size(); ++i)
      EXPECT_EQ(samples.state[order[i]] == SampleState::Traced, i < r.end) << i;
  }
}

// Claims that end at the stop: near it a worker claims only what it traces by then, in
// packet steps, so the trace ends within one small claim of the stop, not a whole chunk.
TEST_F(SphereFixture, ClaimsNearTheStopTakeOnlyWhatFitsBeforeIt) {
  DeadlineTraceOptions o;
  o.chunk = 128;
  EXPECT_EQ(claim_size(o, 10), 128u) << "no cost per ray known: whole chunks";
  o.worker_ns_per_ray = 10.0;
  EXPECT_EQ(claim_size(o, 1'000'000), 128u);
  EXPECT_EQ(claim_size(o, 1280), 128u);
  EXPECT_EQ(claim_size(o, 1000), 112u) << "100 rays fit: seven packets";
  EXPECT_EQ(claim_size(o, 160), 16u);
  EXPECT_EQ(claim_size(o, 0), 16u) << "a claim is never under one packet";
  EXPECT_EQ(claim_size(o, -50), 16u);
  o.claim_step = 500;
  EXPECT_EQ(claim_size(o, 0), 128u) << "the step never exceeds the chunk";

  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 64, 64);
  std::vector<uint32_t> order(64 * 64);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  SampleSet samples(64, 64);
  const Clock clock = [&] { return int64_t(traced_count(samples)); };  // 1 ns per ray, one worker
  DeadlineTraceOptions opt;
  opt.chunk = 128;
  opt.workers = 1;
  opt.worker_ns_per_ray = 1.0;
  const DeadlineTraceResult r = trace_until(ctx, order.data(), 0, order.size(), samples, clock, 1000, opt);
  EXPECT_GE(r.end, 1000u);
  EXPECT_LE(r.end, 1000u + opt.claim_step) << "whole chunks would have ended at 1024";
  EXPECT_EQ(traced_count(samples), r.end);
  // The same on a crew of one helper (the served path).
  SampleSet crew_samples(64, 64);
  const Clock crew_clock = [&] { return int64_t(traced_count(crew_samples)); };
  TraceCrew crew(1);
  opt.crew = &crew;
  const DeadlineTraceResult c = trace_until(ctx, order.data(), 0, order.size(), crew_samples, crew_clock, 1000, opt);
  EXPECT_GE(c.end, 1000u);
  EXPECT_LE(c.end, 1000u + opt.claim_step);
  EXPECT_TRUE(c.abandoned.empty());
  EXPECT_EQ(traced_count(crew_samples), c.end);
}

// No claim straddles the start of the reduced-quality part: a claim shrunk near the stop
// ends there, so [reduced_from, end) is exactly what traced at reduced quality.
TEST_F(SphereFixture, NoClaimStraddlesTheReducedPart) {
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 64, 64);
  ShadingSettings off = shading_preset(ShadingPreset::Primary);
  off.background = {1.0f, 0.0f, 1.0f};
  const TraceContext reduced(*scene, camera, off, 64, 64);
  std::vector<uint32_t> order(64 * 64);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  SampleSet samples(64, 64);
  const Clock clock = [&] { return int64_t(traced_count(samples)); };
  DeadlineTraceOptions opt;
  opt.chunk = 128;
  opt.workers = 1;
  opt.worker_ns_per_ray = 1.0;
  opt.reduced = &reduced;
  opt.reduced_from = 1000;  // inside the claim of 112 that starts at 896
  const DeadlineTraceResult r = trace_until(ctx, order.data(), 0, order.size(), samples, clock, 1100, opt);
  ASSERT_GT(r.end, 1000u);
  for (uint32_t px = 0; px < 1100; ++px) {  // the top rows: background everywhere but the sphere
    if (samples.state[px] != SampleState::Traced) continue;
    SampleSet one(64, 64);
    trace_pixels(px < 1000 ? ctx : reduced, &px, 1, one);
    ASSERT_EQ(std::memcmp(samples.values.rgb.data() + size_t(px) * 3, one.values.rgb.data() + size_t(px) * 3,
                          3 * sizeof(float)), 0)
        << "pixel " << px << " traced at the wrong quality";
  }
}

// Stall tolerance: a crew helper held inside its chunk (as if the OS had descheduled it)
// does not hold the frame: the other helper traces the rest, and the held chunk is dropped
// once abandon_after_ns has passed since the stop, reported for requeueing, and never
// written, even after its helper wakes up.
TEST_F(SphereFixture, ACrewHelperDescheduledMidChunkIsDroppedNotWaitedFor) {
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 32, 32);
  std::vector<uint32_t> order(32 * 32);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  SampleSet samples(32, 32);
  std::atomic<int64_t> t{0};
  std::atomic<bool> claimed{false};
  std::promise<void> wake;
  std::shared_future<void> woken = wake.get_future().share();
  const std::thread::id frame_thread = std::this_thread::get_id();
  // Each reading moves time by 1 us; the frame's first reading waits for the helper's claim,
  // so the helper surely holds a chunk.
  const Clock clock = [&] {
    if (std::this_thread::get_id() == frame_thread)
      while (!claimed.load()) std::this_thread::yield();
    return t.fetch_add(1000) + 1000;
  };
  size_t held = SIZE_MAX;
  DeadlineTraceResult r;
  {
    TraceCrew crew(2);
    DeadlineTraceOptions opt;
    opt.chunk = 64;
    opt.crew = &crew;
    opt.abandon_after_ns = 50'000;
    std::mutex first;
    opt.on_claim = [&](int, size_t start) {
      std::unique_lock<std::mutex> lock(first);  // the first claim of either helper is held
      if (held == SIZE_MAX) {
        held = start;
        lock.unlock();
        claimed.store(true);
        woken.wait();  // descheduled
      }
    };
    r = trace_until(ctx, order.data(), 0, order.size(), samples, clock, 300'000, opt);
    ASSERT_EQ(r.abandoned.size(), 1u);
    EXPECT_EQ(r.abandoned[0], std::make_pair(held, held + 64));
    EXPECT_EQ(r.end, order.size()) << "the other helper traced the rest";
    wake.set_value();
  }  // the crew joins its helper, which has finished its dropped chunk by now
  for (size_t i = 0; i < order.size(); ++i) {
    const bool dropped = i >= held && i < held + 64;
    EXPECT_EQ(samples.state[order[i]], dropped ? SampleState::Missing : SampleState::Traced) << i;
  }
  EXPECT_EQ(r.rays.primary, order.size() - 64);
}

// A dropped chunk's helper stops at its next packet: shade_chunk asks before each packet of
// 16 and reports how far it got; the pixels it did shade are those of a whole run.
TEST_F(SphereFixture, AChunkWhoseOwnerLetsGoStopsAtItsNextPacket) {
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 32, 32);
  std::vector<uint32_t> order(100);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i * 7 % 1024;
  TracedChunk all, part;
  gather_chunk(order.data(), order.size(), 32, all);
  gather_chunk(order.data(), order.size(), 32, part);
  RayCounters rays_all, rays_part;
  EXPECT_EQ(shade_chunk(ctx, all, rays_all), order.size());
  int asked = 0;
  EXPECT_EQ(shade_chunk(ctx, part, rays_part, [&] { return ++asked <= 3; }), 48u);
  EXPECT_EQ(asked, 4) << "asked once per packet, and once more where it stopped";
  EXPECT_EQ(rays_part.primary, 48u);
  for (size_t i = 0; i < 48; ++i) EXPECT_EQ(part.rgb[i], all.rgb[i]) << i;
}

// A stop of "never" (what a frame's least base lattice is traced with) waits for every
// chunk on the crew: nothing is dropped, whatever the clock reads (the let-go time saturates).
TEST_F(SphereFixture, ACrewWithNoStopTracesEveryChunk) {
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 32, 32);
  std::vector<uint32_t> order(32 * 32);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  SampleSet samples(32, 32);
  std::atomic<int64_t> t{std::numeric_limits<int64_t>::max() / 2};
  const Clock clock = [&] { return t.fetch_add(1'000'000) + 1'000'000; };  // 1 ms a reading
  TraceCrew crew(2);
  DeadlineTraceOptions opt;
  opt.chunk = 64;
  opt.crew = &crew;
  const DeadlineTraceResult r =
      trace_until(ctx, order.data(), 0, order.size(), samples, clock, std::numeric_limits<int64_t>::max(), opt);
  EXPECT_TRUE(r.abandoned.empty());
  EXPECT_EQ(r.end, order.size());
  EXPECT_EQ(std::count(samples.state.begin(), samples.state.end(), SampleState::Traced), std::ptrdiff_t(order.size()));
}

TEST_F(SphereFixture, NoBudgetTracesNothingAndAWholeBudgetTracesAll) {
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 32, 32);
  std::vector<uint32_t> order(32 * 32);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  SampleSet a(32, 32), b(32, 32);
  const Clock late = [] { return int64_t(100); };
  EXPECT_EQ(trace_until(ctx, order.data(), 0, order.size(), a, late, 50).end, 0u);
  EXPECT_EQ(trace_until(ctx, order.data(), 0, order.size(), b, late, 1000).end, order.size());
}

TEST(PostTraceReserve, StartsAtTheCalibrationThenFollowsTheSecondWorstRecentFrame) {
  PostTraceReserve r(10'000'000, 1.0);  // bound + 1 x median: above the start margin throughout
  EXPECT_EQ(r.reserve_ns(), 20'000'000);  // the calibration is bound and median
  r.record(4'000'000);
  EXPECT_EQ(r.bound_ns(), 4'000'000);  // one measurement: that one
  EXPECT_EQ(r.reserve_ns(), 8'000'000);
  r.record(2'000'000);
  r.record(40'000'000);  // one outlier alone is ignored
  EXPECT_EQ(r.bound_ns(), 4'000'000);
  EXPECT_EQ(r.reserve_ns(), 8'000'000);  // median of 2, 4, 40
  r.record(30'000'000);  // so is the frame right after it (the same hiccup)
  EXPECT_EQ(r.bound_ns(), 4'000'000);
  r.record(1'000'000);
  r.record(20'000'000);  // a second hiccup is not
  EXPECT_EQ(r.bound_ns(), 20'000'000);
  for (size_t i = 0; i < PostTraceReserve::kWindow; ++i) r.record(1'000'000);
  EXPECT_EQ(r.bound_ns(), 1'000'000);  // old outliers age out of the window
  EXPECT_EQ(r.reserve_ns(), 2'000'000);
}

// The margin is a share of the median: a spiky machine's reserve is its bound plus a little,
// not its bound scaled up.
TEST(PostTraceReserve, TheMarginIsAShareOfTheMedianNotOfTheBound) {
  PostTraceReserve r(1'000'000, 0.5);
  for (int i = 0; i < 200; ++i) r.record(i % 50 == 10 ? 12'000'000 : 6'000'000);  // a slow frame in 50
  EXPECT_EQ(r.bound_ns(), 12'000'000);
  EXPECT_EQ(r.reserve_ns(), 15'000'000);  // 12 + 0.5 x 6, where x1.5 would give 18
  PostTraceReserve floored(1'000'000, 0.5, 2'000'000);
  for (int i = 0; i < 200; ++i) floored.record(1'000'000);
  EXPECT_EQ(floored.reserve_ns(), 3'000'000);  // half the median is less than the floor
}

// A slow patch of the machine spans many frames: it is one hiccup, not many, so once it is
// the worst it alone does not hold the reserve up; a second patch does.
TEST(PostTraceReserve, ASlowPatchCountsAsOneHiccup) {
  PostTraceReserve r(1'000'000, 1.0);
  for (int i = 0; i < 100; ++i) r.record(1'000'000);
  for (int i = 0; i < 6; ++i) r.record(10'000'000 + i);  // six slow frames in a row
  for (int i = 0; i < 100; ++i) r.record(1'000'000);
  EXPECT_EQ(r.bound_ns(), 1'000'000);
  for (int i = 0; i < 3; ++i) r.record(8'000'000);  // another patch, later
  for (int i = 0; i < 10; ++i) r.record(1'000'000);
  EXPECT_EQ(r.bound_ns(), 8'000'000);
  EXPECT_EQ(r.reserve_ns(), 9'000'000);
  // Across the ring's wrap: the oldest and the newest frames are not neighbours.
  r.record(9'000'000);
  for (size_t i = 0; i + 2 < PostTraceReserve::kWindow; ++i) r.record(1'000'000);
  r.record(10'000'000);  // the window is now 9, 1, ..., 1, 10
  EXPECT_EQ(r.bound_ns(), 9'000'000);
}

TEST(PostTraceReserve, TheFirstFramesGetAWiderMargin) {
  PostTraceReserve r(4'000'000, 0.25);
  EXPECT_EQ(r.reserve_ns(), 7'000'000);  // the calibration, x1.75 while nothing is measured
  for (size_t i = 1; i < PostTraceReserve::kSettled; ++i) r.record(2'000'000);
  EXPECT_EQ(r.reserve_ns(), 3'500'000);
  r.record(2'000'000);
  EXPECT_EQ(r.reserve_ns(), 2'500'000);  // settled: the bound plus a quarter of the median
}

// A hiccup among the first frames raises the bound, not the start margin: the margin stays
// a share of the median (1.75 x the bound would add the hiccup again).
TEST(PostTraceReserve, AnEarlyHiccupRaisesTheBoundNotTheStartMargin) {
  PostTraceReserve r(4'000'000, 0.25);
  for (int i = 0; i < 10; ++i) r.record(i == 3 || i == 7 ? 8'000'000 : 4'000'000);  // two slow frames
  EXPECT_EQ(r.bound_ns(), 8'000'000);
  EXPECT_EQ(r.reserve_ns(), 11'000'000);  // 8 + 0.75 x 4, where 1.75 x 8 was 14
}

// The plan clock's line costs: a scale not planned at yet starts from the nearest finer
// scale's (a coarser plan costs no more), and each scale then keeps its own.
// Fading lowers every stage's estimate, the depth pass's too: one slow depth pass must not
// keep a view's lines away for good.
TEST(FeatureCostBook, FadingLowersEveryStageTheDepthPassToo) {
  FeatureStageNs cost{1'000'000, 2'000'000, 3'000'000, 4'000'000};
  cost.fade(9, 10);
  EXPECT_EQ(cost.lines, 900'000);
  EXPECT_EQ(cost.visibility, 1'800'000);
  EXPECT_EQ(cost.splats, 2'700'000);
  EXPECT_EQ(cost.depth, 3'600'000);
}

TEST(FeatureCostBook, ANewScaleStartsFromTheNearestFinerOne) {
  FeatureCostBook book;
  EXPECT_EQ(book.at(2).lines, 0);  // nothing known: free
  book.at(2) = {1'000'000, 2'000'000, 5'000'000};
  const FeatureStageNs eighth = book.at(8);
  EXPECT_EQ(eighth.lines, 1'000'000);
  EXPECT_EQ(eighth.visibility, 2'000'000);
  EXPECT_EQ(eighth.splats, 5'000'000);
  book.at(8) = {300'000, 400'000, 500'000};  // measured there: its own from now on
  EXPECT_EQ(book.at(8).splats, 500'000);
  EXPECT_EQ(book.at(2).splats, 5'000'000);
  EXPECT_EQ(book.at(4).splats, 5'000'000);  // the nearest finer scale is 2, not 8
  EXPECT_EQ(book.at(1).splats, 0);          // none finer than 1
}

// The lines order only the rays past the base lattice: at 60 fps on a dense mesh the
// lattice takes most of the trace, and lines that cost more than half of what is left past
// it are not worth their time; at 30 fps the same lines are.
TEST(FeatureCostBook, LinesAreWorthTheirTimeOnlyAgainstTheRaysTheyOrder) {
  const int64_t lines = 1'600'000;             // lines, visibility and splats: 1.6 ms
  const size_t base = 2650;                    // a Buddha's base lattice at 1024x768
  const double ns_per_ray = 2200.0;            // 5.83 ms for the lattice
  EXPECT_FALSE(lines_worth_their_time(lines, 8'000'000, base, ns_per_ray, 0.5)) << "2.2 ms past the lattice";
  EXPECT_TRUE(lines_worth_their_time(lines, 24'000'000, base, ns_per_ray, 0.5)) << "18 ms past it";
  EXPECT_TRUE(lines_worth_their_time(lines, 9'100'000, base, ns_per_ray, 0.5)) << "3.27 ms past it: just";
  EXPECT_FALSE(lines_worth_their_time(lines, 9'000'000, base, ns_per_ray, 0.5));
  EXPECT_FALSE(lines_worth_their_time(lines, 4'000'000, base, ns_per_ray, 0.5)) << "the lattice alone overruns";
  EXPECT_TRUE(lines_worth_their_time(lines, 8'000'000, base, ns_per_ray, 0.0)) << "off";
  EXPECT_TRUE(lines_worth_their_time(lines, 8'000'000, base, 0.0, 0.5)) << "no cost per ray known yet";
  EXPECT_TRUE(lines_worth_their_time(0, 4'000'000, base, ns_per_ray, 0.5)) << "lines never weighed: run them once";
}

// A session clock that moves by `step` every time anything reads it.
using test::SteppingClock;

// A small pattern-mode request (PNG, so nothing lossy) for the session tests.
FrameRequest pattern_request(int width, int height, double deadline_ms) {
  FrameRequest req;
  req.width = width;
  req.height = height;
  req.mode = SamplingMode::Pattern;
  req.encoding = ImageFormat::Png;
  req.deadline_ms = deadline_ms;
  return req;
}

void still_camera_converges_to_the_full_render(TraceCrew* crew, bool reuse = false) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  ShadingSettings shading = shading_preset(ShadingPreset::SciVis);
  shading.ao_samples = 2;
  SteppingClock clock(200'000);  // 0.2 ms per reading
  SessionOptions opt;
  opt.initial_reserve_ns = 1'000'000;
  opt.reserve_margin = 0.25;  // this clock's 4 ms deadline leaves room for a tracing window with it
  opt.reserve_min_margin_ns = 0;
  opt.trace.chunk = 64;
  opt.trace.abandon_after_ns = int64_t(1) << 60;  // no drops here (they have their own test)
  opt.reuse_samples = reuse;
  FrameSession session(scene, nullptr, shading, clock.source(), opt);
  FrameRequest req;
  req.width = 48;
  req.height = 40;
  req.mode = SamplingMode::Pattern;  // no feature cache needed
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  req.deadline_ms = 4.0;
  if (crew) {  // a helper runs in real time, not on this clock: a ray cap paces the frames instead
    req.crew = crew;
    req.deadline_ms = 1000.0;
    req.max_rays = 256;
  }
  req.encoding = ImageFormat::Png;
  int frames = 0;
  size_t last_traced = 0;
  bool refined_seen = false;
  RenderedFrame f;
  do {
    req.arrival_ns = clock.t.load();
    f = session.render(req);
    EXPECT_GE(f.stats.pixels_traced, last_traced) << "samples are kept between frames";
    last_traced = f.stats.pixels_traced;
    refined_seen |= f.stats.refined;
    // Every frame on the way shows the display codes of its reconstruction, the pixels still
    // background (filled with one code, not looked up) included.
    EXPECT_TRUE(f.display.rgb == DisplayTransform().to_display(session.progressive_image().value()).rgb)
        << "frame " << frames;
    ++frames;
  } while (!f.stats.converged && frames < 500);
  ASSERT_TRUE(f.stats.converged);
  EXPECT_GT(frames, 1) << "the budget should need several frames";
  EXPECT_TRUE(refined_seen);
  ImageRGBf full;
  render_full(TraceContext(*scene, req.camera, shading, req.width, req.height), full);
  const std::optional<ImageRGBf> converged = session.progressive_image();
  ASSERT_TRUE(converged.has_value());
  EXPECT_TRUE(converged->rgb == full.rgb);
  // What is shown was converted row by row inside the reconstruction: the same bytes as the
  // display transform of the whole frame.
  EXPECT_TRUE(f.display.rgb == DisplayTransform().to_display(full).rgb);
  // A moved camera starts over. Its queue is written only as far as the first frame could
  // trace it (the session knows the cost of a pixel now), and completed on the way: the
  // view still converges to its full render, bit for bit.
  req.camera = orbit_camera(scene->bounds(), Orbit{35.0f, 25.0f, 1.6f});
  req.arrival_ns = clock.t.load();
  f = session.render(req);
  EXPECT_FALSE(f.stats.refined);
  // With reuse the new view starts from the last one's samples, and still converges to its
  // own full render: the reused pixels are traced again once its queue is done.
  if (reuse) {
    EXPECT_GT(f.stats.reused_pixels, size_t(48 * 40) / 4);
  }
  bool completed = f.stats.queue_completed;
  for (frames = 0; !f.stats.converged && frames < 500; ++frames) {
    req.arrival_ns = clock.t.load();
    f = session.render(req);
    completed |= f.stats.queue_completed;
  }
  ASSERT_TRUE(f.stats.converged);
  if (!crew) {
    EXPECT_TRUE(completed) << "the new view's queue was planned in part";
  }
  render_full(TraceContext(*scene, req.camera, shading, req.width, req.height), full);
  EXPECT_TRUE(session.progressive_image().value().rgb == full.rgb);
}

// A full-quality frame traced in parts (the server's scheduler runs frames between them) is
// the full render, bit for bit, and each part after the first is sized by the measured cost
// of a tile to about kFullPartNs.
TEST(FrameSession, AFullFrameInPartsIsTheFullRenderBitForBit) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  ShadingSettings shading = shading_preset(ShadingPreset::SciVis);
  shading.ao_samples = 2;
  SteppingClock clock(100'000);  // 0.1 ms per reading: a part of 16 tiles measures 6.25 us a tile
  FrameSession session(scene, nullptr, shading, clock.source());
  FrameRequest req = pattern_request(160, 128, 100.0);  // 10 x 8 tiles
  req.mode = SamplingMode::Full;
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  int parts = 0;
  const RenderedFrame f = session.render_full_in_parts(req, [&](const std::function<void()>& part) {
    ++parts;
    part();
  });
  // 16 tiles first, then 4 ms / 6.25 us = 640 tiles a part: the other 64 in one, then the encoding.
  EXPECT_EQ(parts, 3);
  ImageRGBf full;
  render_full(TraceContext(*scene, req.camera, shading, req.width, req.height), full);
  EXPECT_TRUE(f.display.rgb == DisplayTransform().to_display(full).rgb);
  EXPECT_TRUE(f.stats.converged);
  EXPECT_EQ(f.stats.pixels_traced, size_t(160 * 128));
  EXPECT_TRUE(session.render(req).display.rgb == f.display.rgb) << "render() in Full mode is the same frame";
}

TEST(FrameSession, StillCameraConvergesToTheFullRenderBitForBit) { still_camera_converges_to_the_full_render(nullptr); }

// The same with a crew helper tracing beside the frame's thread (gather, shade, commit).
TEST(FrameSession, StillCameraConvergesBitForBitWithATraceCrew) {
  TraceCrew crew(1);
  still_camera_converges_to_the_full_render(&crew);
}

// Past the full render: a still view goes on to FrameRequest::still_spp samples per pixel,
// frame by frame, and ends as render_accumulated's image bit for bit (its passes in its order).
TEST(FrameSession, AStillViewAccumulatesToItsSamplesPerPixelBitForBit) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  ShadingSettings shading = shading_preset(ShadingPreset::SciVis);
  shading.ao_samples = 2;
  SteppingClock clock(200'000);
  SessionOptions opt;
  opt.initial_reserve_ns = 1'000'000;
  opt.reserve_margin = 0.25;
  opt.reserve_min_margin_ns = 0;
  FrameSession session(scene, nullptr, shading, clock.source(), opt);
  FrameRequest req = pattern_request(48, 40, 4.0);
  req.still_spp = 4;
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  RenderedFrame f;
  int frames = 0, most_spp = 1;
  bool full_seen = false;
  do {
    req.arrival_ns = clock.t.load();
    f = session.render(req);
    full_seen |= f.stats.traced_fraction == 1.0 && f.stats.samples_per_pixel == 1;
    EXPECT_GE(f.stats.samples_per_pixel, most_spp) << "samples only accumulate";
    most_spp = f.stats.samples_per_pixel;
    ++frames;
  } while (!f.stats.converged && frames < 1000);
  ASSERT_TRUE(f.stats.converged);
  EXPECT_TRUE(full_seen) << "the 1-sample image comes first, unconverged";
  EXPECT_EQ(f.stats.samples_per_pixel, 4);
  ImageRGBf four;
  render_accumulated(TraceContext(*scene, req.camera, shading, req.width, req.height), 4, four);
  EXPECT_TRUE(f.display.rgb == DisplayTransform().to_display(four).rgb);
}

TEST(FrameSession, StillCameraConvergesBitForBitWithSampleReuse) { still_camera_converges_to_the_full_render(nullptr, true); }

TEST(FrameSession, StillCameraConvergesBitForBitWithSampleReuseAndACrew) {
  TraceCrew crew(1);
  still_camera_converges_to_the_full_render(&crew, true);
}

TEST(FrameSession, LowPriorityRaysTraceAtReducedQualityAndAreRedoneBeforeConvergence) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  ShadingSettings shading = shading_preset(ShadingPreset::SciVis);
  shading.ao_samples = 4;
  FrameRequest req;
  req.width = 48;
  req.height = 40;
  req.mode = SamplingMode::Pattern;
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  req.encoding = ImageFormat::Png;
  req.reduced_quality_bucket = 1;  // everything after the base lattice at reduced quality
  ImageRGBf full;
  render_full(TraceContext(*scene, req.camera, shading, req.width, req.height), full);

  // Time to spare: the frame redoes its reduced pixels at full quality and is the full render.
  {
    ManualClock clock;  // time stands still
    FrameSession session(scene, nullptr, shading, clock.source());
    req.deadline_ms = 1000.0;
    const RenderedFrame f = session.render(req);
    EXPECT_GT(f.stats.reduced_rays, 0u);
    EXPECT_TRUE(f.stats.converged);
    EXPECT_TRUE(session.progressive_image().value().rgb == full.rgb);
  }
  // A budget that runs out: the first frame keeps reduced samples, the still view's passes
  // trace at full quality and redo them before converging.
  SteppingClock clock(200'000);
  SessionOptions opt;
  opt.initial_reserve_ns = 1'000'000;
  opt.reserve_margin = 0.25;  // this clock's 4 ms deadline leaves room for a tracing window with it
  opt.reserve_min_margin_ns = 0;
  opt.trace.chunk = 64;
  FrameSession session(scene, nullptr, shading, clock.source(), opt);
  req.deadline_ms = 4.0;
  req.arrival_ns = clock.t.load();
  RenderedFrame f = session.render(req);
  EXPECT_GT(f.stats.reduced_rays, 0u);
  EXPECT_LT(f.stats.reduced_rays, f.stats.rays_this_frame) << "the base lattice stays at full quality";
  EXPECT_FALSE(f.stats.converged);
  int frames = 1;
  while (!f.stats.converged && frames < 500) {
    req.arrival_ns = clock.t.load();
    f = session.render(req);
    EXPECT_EQ(f.stats.reduced_rays, 0u) << "a still view's passes trace at full quality";
    ++frames;
  }
  ASSERT_TRUE(f.stats.converged);
  EXPECT_TRUE(session.progressive_image().value().rgb == full.rgb);
}

TEST(FrameSession, AViewShortOfTimeIsOneThatCoversFewBaseLattices) {
  // The Buddha at 1024x768: a 2650-ray lattice at 1.6 us a pixel is 4.2 ms; three are 12.7 ms.
  EXPECT_TRUE(view_short_of_time(8.5e6, 2650, 1600.0, 3.0)) << "60 fps: 8.5 ms to the stop";
  EXPECT_FALSE(view_short_of_time(20e6, 2650, 1600.0, 3.0)) << "30 fps: 20 ms";
  EXPECT_FALSE(view_short_of_time(8.5e6, 2650, 1600.0, 0.0)) << "off";
  EXPECT_FALSE(view_short_of_time(8.5e6, 2650, 0.0, 3.0)) << "no cost per pixel known yet";
  EXPECT_FALSE(view_short_of_time(8.5e6, 0, 1600.0, 3.0)) << "no lattice";
}

// The automatic quality knob: a new view short of time traces past its base lattice with
// half the AO samples; a session's first view (no cost known), a request that says -1, and
// a session with the knob off trace at full quality.
TEST(FrameSession, ANewViewShortOfTimeTracesPastItsLatticeAtReducedQuality) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  ShadingSettings shading = shading_preset(ShadingPreset::SciVis);
  shading.ao_samples = 4;
  auto two_views = [&](double below_lattices, int bucket) {
    SteppingClock clock(200'000);
    SessionOptions opt;
    opt.initial_reserve_ns = 1'000'000;
    opt.reserve_margin = 0.25;
    opt.reserve_min_margin_ns = 0;
    opt.trace.chunk = 64;
    opt.reduce_below_lattices = below_lattices;
    FrameSession session(scene, nullptr, shading, clock.source(), opt);
    FrameRequest req = pattern_request(48, 40, 12.0);  // room for the reserve the first view teaches
    req.reduced_quality_bucket = bucket;
    std::vector<FrameStats> stats;
    for (float az : {30.0f, 40.0f}) {
      req.camera = orbit_camera(scene->bounds(), Orbit{az, 25.0f, 1.6f});
      req.arrival_ns = clock.t.load();
      stats.push_back(session.render(req).stats);
    }
    return stats;
  };
  const std::vector<FrameStats> always = two_views(1e9, 0);
  EXPECT_EQ(always[0].reduced_rays, 0u) << "no cost per pixel known in the first view";
  EXPECT_GT(always[1].reduced_rays, 0u);
  EXPECT_GT(always[1].base_rays, 0u);
  EXPECT_LE(always[1].reduced_rays, always[1].rays_this_frame - always[1].base_rays)
      << "the base lattice stays at full quality";
  EXPECT_EQ(two_views(1e9, -1)[1].reduced_rays, 0u) << "the request says never";
  EXPECT_EQ(two_views(0.0, 0)[1].reduced_rays, 0u) << "the session's knob is off";
}

TEST(FrameSession, APlanThatEatsTheDeadlinePlansTheNextViewsCoarser) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  FrameRequest req = pattern_request(64, 48, 20.0);
  // Every clock reading costs 10 ms, so a plan (bracketed by a few readings) takes well over
  // 35 % of a 20 ms deadline at any scale: the first view plans at the requested scale, the
  // next ones as coarse as allowed.
  SteppingClock slow(10'000'000);
  FrameSession session(scene, nullptr, shading_preset(ShadingPreset::Primary), slow.source());
  std::vector<int> scales;
  for (int i = 0; i < 4; ++i) {
    req.camera = orbit_camera(scene->bounds(), Orbit{30.0f + 5.0f * float(i), 25.0f, 1.6f});  // a new view each time
    req.arrival_ns = slow.t.load();
    scales.push_back(session.render(req).stats.featurebuf_scale);
  }
  EXPECT_EQ(scales, (std::vector<int>{2, 8, 8, 8}));
  // A quick plan keeps the requested scale.
  ManualClock still;
  FrameSession quick(scene, nullptr, shading_preset(ShadingPreset::Primary), still.source());
  for (int i = 0; i < 3; ++i) {
    req.camera = orbit_camera(scene->bounds(), Orbit{30.0f + 5.0f * float(i), 25.0f, 1.6f});
    EXPECT_EQ(quick.render(req).stats.featurebuf_scale, 2);
  }
  // Back to the requested scale once the deadline leaves room: 10 ms readings against 10 s.
  req.deadline_ms = 10'000.0;
  req.camera = orbit_camera(scene->bounds(), Orbit{80.0f, 25.0f, 1.6f});
  req.arrival_ns = slow.t.load();
  EXPECT_EQ(session.render(req).stats.featurebuf_scale, 2);
}

// Plan costs measured before the session (the server's calibration of its scene) make its
// first view plan where admission reckoned it would: the finest scale under the fine share,
// counted from the coarsest, not the request's finest.
TEST(FrameSession, MeasuredPlanCostsChooseTheFirstViewsScale) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  FrameRequest req = pattern_request(64, 48, 33.3);  // fine share: 4 ms
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  ManualClock clock;
  SessionOptions options;
  options.initial_plan_ns = {{2, 20e6}, {4, 3e6}, {8, 1e6}};
  FrameSession seeded(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source(), options);
  EXPECT_EQ(seeded.render(req).stats.featurebuf_scale, 4);
  FrameSession unseeded(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source());
  EXPECT_EQ(unseeded.render(req).stats.featurebuf_scale, 2) << "without measurements: the request's scale";
  // The first plan at a scale is cold: however long it takes, the seed stands until the second.
  SteppingClock cold(2'000'000);  // 2 ms a reading: a plan of well over the 4 ms fine share
  FrameSession first(scene, nullptr, shading_preset(ShadingPreset::Primary), cold.source(), options);
  req.arrival_ns = cold.t.load();
  EXPECT_EQ(first.render(req).stats.featurebuf_scale, 4);
  req.camera = orbit_camera(scene->bounds(), Orbit{40.0f, 25.0f, 1.6f});
  req.arrival_ns = cold.t.load();
  EXPECT_EQ(first.render(req).stats.featurebuf_scale, 4) << "the cold plan did not count";
  req.camera = orbit_camera(scene->bounds(), Orbit{50.0f, 25.0f, 1.6f});
  req.arrival_ns = cold.t.load();
  EXPECT_EQ(first.render(req).stats.featurebuf_scale, 8) << "the second, as slow, did";
}

// A frame that waited (a still behind others) plans at the scale the time left to its due
// affords, not its whole deadline: its plan is not cut short for the frames after it.
TEST(FrameSession, AFrameThatWaitedPlansAtTheScaleItsTimeLeftAffords) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  FrameRequest req = pattern_request(64, 48, 100.0);  // fine share 12 ms: 1/4 (8 ms) when on time
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  ManualClock clock;
  clock.set(1'000'000'000);
  SessionOptions options;
  options.initial_plan_ns = {{2, 20e6}, {4, 8e6}, {8, 2e6}};
  FrameSession on_time(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source(), options);
  req.arrival_ns = clock.now();
  EXPECT_EQ(on_time.render(req).stats.featurebuf_scale, 4);
  FrameSession waited(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source(), options);
  req.arrival_ns = clock.now() - 80'000'000;  // 20 ms left: 8 ms would be 40 % of it
  EXPECT_EQ(waited.render(req).stats.featurebuf_scale, 8);
  // One that must yield to a waiting frame soon counts the time to the yield.
  FrameSession yielding(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source(), options);
  const std::atomic<int64_t> yield{clock.now() + 10'000'000};
  req.arrival_ns = clock.now();
  req.yield_ns = &yield;
  EXPECT_EQ(yielding.render(req).stats.featurebuf_scale, 8);
}

// A frame whose trace stops at the scheduler's yield gives way (FrameRequest::give_way) and
// then traces on to its own stop, the other frames' time left out of its trace cost.
TEST(FrameSession, AFrameThatGivesWayTracesOnToItsStop) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  FrameRequest req = pattern_request(48, 40, 1000.0);
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  ManualClock clock;  // time stands still but for the frames given way to
  clock.set(1'000'000'000);
  std::atomic<int64_t> yield{0};  // a frame due sooner is waiting from the start
  req.yield_ns = &yield;
  req.arrival_ns = clock.now();
  FrameSession stopped(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source());
  EXPECT_EQ(stopped.render(req).stats.rays_this_frame, 0u) << "without a way to give way, it ends at the yield";
  int gave_way = 0;
  req.give_way = [&] {
    ++gave_way;
    clock.advance(5'000'000);  // the other frame's 5 ms
    yield = INT64_MAX;         // nobody waits now
    return true;
  };
  FrameSession giving(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source());
  const FrameStats st = giving.render(req).stats;
  EXPECT_EQ(gave_way, 1);
  EXPECT_TRUE(st.converged) << "traced on to the end of its queue";
  EXPECT_LT(st.trace_ms, 1.0) << "the 5 ms of the frame given way to are not its trace time";
}

// A still or a cold session starts from what an earlier session of its look learnt
// (FrameCosts): its first new view is planned and budgeted as that session's next one.
TEST(FrameSession, ASessionSeededWithAnothersCostsPlansItsFirstViewAsThatOnesNext) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  const ShadingSettings shading = shading_preset(ShadingPreset::Fast);
  SessionOptions opt;
  opt.initial_reserve_ns = 3'000'000;
  opt.trace.abandon_after_ns = int64_t(1) << 60;
  SteppingClock train(100'000);
  FrameSession trained(scene, nullptr, shading, train.source(), opt);
  FrameRequest req = pattern_request(64, 48, 20.0);
  for (int i = 0; i < 4; ++i) {  // new views: plan, trace and post-trace costs learnt
    req.camera = orbit_camera(scene->bounds(), Orbit{20.0f * float(i), 25.0f, 1.6f});
    req.arrival_ns = train.t.load();
    trained.render(req);
  }
  SessionOptions seeded_opt = opt;
  seeded_opt.costs = trained.costs();
  SteppingClock b(100'000), c(100'000);
  FrameSession seeded(scene, nullptr, shading, b.source(), seeded_opt);
  FrameSession cold(scene, nullptr, shading, c.source(), opt);
  EXPECT_EQ(seeded.least_frame_ns(ImageFormat::Png), trained.least_frame_ns(ImageFormat::Png));
  EXPECT_GT(seeded.least_frame_ns(ImageFormat::Png), 0.0) << "the seed carries what the least frame needs";
  EXPECT_EQ(cold.least_frame_ns(ImageFormat::Png), 0.0) << "a cold session knows nothing to refuse on";
  EXPECT_EQ(seeded.reserve_ns(ImageFormat::Png), trained.reserve_ns(ImageFormat::Png));
  EXPECT_NE(cold.reserve_ns(ImageFormat::Png), trained.reserve_ns(ImageFormat::Png));
  req.camera = orbit_camera(scene->bounds(), Orbit{130.0f, 25.0f, 1.6f});
  trained.forget_view();
  req.arrival_ns = train.t.load();
  const FrameStats next = trained.render(req).stats;
  req.arrival_ns = b.t.load();
  const FrameStats first = seeded.render(req).stats;
  EXPECT_FALSE(first.refined);
  EXPECT_EQ(first.featurebuf_scale, next.featurebuf_scale);
  EXPECT_EQ(first.base_rays, next.base_rays);
}

// PNG and JPEG each learn their own post-trace reserve: a frame's trace budget leaves room
// for the encoding it asked for, and a frame in one encoding leaves the other's alone.
TEST(FrameSession, AnEncodingsReserveFollowsItsOwnMeasuredCost) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  SessionOptions opt;
  opt.initial_reserve_ns = 1'000'000;
  opt.reserve_min_margin_ns = 0;
  FrameCosts costs;
  costs.post_trace[encoding_index(ImageFormat::Jpeg)] = PostTraceReserve(2'000'000, 0.5, 0);
  costs.post_trace[encoding_index(ImageFormat::Png)] = PostTraceReserve(12'000'000, 0.5, 0);
  costs.post_trace_measured = {true, true};
  opt.costs = costs;
  ManualClock still;  // time stands still: the budget is the deadline less the reserve
  FrameSession session(scene, nullptr, shading_preset(ShadingPreset::Primary), still.source(), opt);
  FrameRequest req = pattern_request(32, 24, 40.0);
  req.camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  req.max_rays = 16;
  req.encoding = ImageFormat::Jpeg;
  const double jpeg_budget = session.render(req).stats.budget_ms;
  session.forget_view();
  req.encoding = ImageFormat::Png;
  const double png_budget = session.render(req).stats.budget_ms;
  EXPECT_NEAR(jpeg_budget, 40.0 - 2.0 * 1.75, 1e-9);  // unsettled: the bound plus 0.75 of the median
  EXPECT_NEAR(png_budget, 40.0 - 12.0 * 1.75, 1e-9);
  // A PNG frame whose post-trace work took 5 ms of a stepping clock moves the PNG reserve only.
  SteppingClock clock(1'000'000);
  opt.costs.reset();
  FrameSession fresh(scene, nullptr, shading_preset(ShadingPreset::Primary), clock.source(), opt);
  EXPECT_FALSE(fresh.calibrated(ImageFormat::Png));
  req.arrival_ns = clock.t.load();
  fresh.render(req);
  EXPECT_TRUE(fresh.calibrated(ImageFormat::Png));
  EXPECT_FALSE(fresh.calibrated(ImageFormat::Jpeg));
  EXPECT_NE(fresh.reserve_ns(ImageFormat::Png), fresh.reserve_ns(ImageFormat::Jpeg));
  EXPECT_EQ(fresh.reserve_ns(ImageFormat::Jpeg), 1'000'000 + 750'000) << "the JPEG reserve is still its default";
}

// The least frame's post-trace part is what the recent slow frames took, not the typical
// one: a still admitted on the typical figure ran late whenever its encoding was slow.
TEST(FrameSession, TheLeastFrameKeepsARecentSlowEncodingAndForgetsItSlowly) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  SteppingClock clock(20'000);  // each reading 20 us later: a frame's stages take what they read
  FrameSession session(scene, nullptr, shading_preset(ShadingPreset::Fast), clock.source());
  FrameRequest req;
  req.width = 48;
  req.height = 40;
  req.mode = SamplingMode::Pattern;
  req.encoding = ImageFormat::Png;
  req.deadline_ms = 1000.0;
  auto frame = [&](float azimuth) {
    req.camera = orbit_camera(scene->bounds(), Orbit{azimuth, 20.0f, 2.0f});
    req.arrival_ns = clock.t.load();
    const FrameStats st = session.render(req).stats;
    return (st.reconstruct_ms + st.display_ms + st.encode_ms) * 1e6;
  };
  for (int i = 0; i < 3; ++i) frame(10.0f * float(i));
  const double typical = session.least_frame(ImageFormat::Png).post_ns;
  ASSERT_GT(typical, 0.0);
  clock.step = 200'000;  // one slow frame: ten times the time per reading
  const double slow = frame(40.0f);
  ASSERT_GT(slow, 5.0 * typical);
  EXPECT_DOUBLE_EQ(session.least_frame(ImageFormat::Png).post_ns, slow);
  clock.step = 20'000;
  const double next = frame(50.0f);
  EXPECT_DOUBLE_EQ(session.least_frame(ImageFormat::Png).post_ns, std::max(next, kPostHighDecay * slow));
  for (int i = 0; i < 400; ++i) frame(60.0f + float(i));  // forgotten within a few hundred frames
  EXPECT_LT(session.least_frame(ImageFormat::Png).post_ns, 2.0 * typical);
}

// The least a frame takes, which an impossible deadline is refused with: the coarsest plan
// without its lines, a quarter of the base lattice in the coarse look, the encoding's stages.
TEST(FrameSession, TheLeastFrameIsTheBarePlanAQuarterLatticeAndTheEncoding) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  FrameCosts costs;
  costs.plan = PlanScaleBook(std::map<int, double>{{kCoarsestPlanScale, 3e6}});
  costs.features.at(kCoarsestPlanScale) = FeatureStageNs{600'000, 300'000, 100'000, 0};
  costs.coarse_ns_per_pixel = 1000.0;
  costs.ns_per_pixel = 4000.0;
  costs.base_rays = 401;  // a quarter: 101
  costs.post_stages_ns = {1.5e6, 6e6};
  costs.post_trace_measured = {true, true};
  SessionOptions opt;
  opt.costs = costs;
  ManualClock clock;
  FrameSession session(scene, nullptr, shading_preset(ShadingPreset::Fast), clock.source(), opt);
  const FrameSession::LeastFrame png = session.least_frame(ImageFormat::Png);
  EXPECT_DOUBLE_EQ(png.plan_ns, 2e6);
  EXPECT_DOUBLE_EQ(png.lattice_ns, 101'000.0);
  EXPECT_DOUBLE_EQ(png.post_ns, 6e6);
  EXPECT_DOUBLE_EQ(session.least_frame_ns(ImageFormat::Jpeg), 2e6 + 101'000.0 + 1.5e6);
  session.fade_least_frame(0.5);  // refusals lower the measured parts, not the plan
  EXPECT_DOUBLE_EQ(session.least_frame_ns(ImageFormat::Png), 2e6 + 50'500.0 + 3e6);
  costs.post_stages_ns = {0.0, 0.0};  // never measured: nothing to refuse on
  opt.costs = costs;
  FrameSession unmeasured(scene, nullptr, shading_preset(ShadingPreset::Fast), clock.source(), opt);
  EXPECT_EQ(unmeasured.least_frame_ns(ImageFormat::Png), 0.0);
}

TEST(FixedCosts, ReckonAFrameAtTheScaleItsDeadlineAffords) {
  FixedCosts costs;  // 640x480: plans of 9.2, 4.9 and 1.8 ms
  costs.plan_ns_per_pixel = {{2, 30.0}, {4, 16.0}, {8, 6.0}};
  costs.post_ns_per_pixel = 5.0;
  EXPECT_DOUBLE_EQ(costs.ns_per_pixel(640, 480, 33.3), 6.0 + 5.0);    // 4.9 ms > 12 % of 33.3: 1/8
  EXPECT_DOUBLE_EQ(costs.ns_per_pixel(640, 480, 50.0), 16.0 + 5.0);   // 4.9 ms < 6 ms: 1/4
  EXPECT_DOUBLE_EQ(costs.ns_per_pixel(640, 480, 100.0), 30.0 + 5.0);  // 9.2 ms < 12 ms: 1/2
  EXPECT_DOUBLE_EQ(costs.ns_per_pixel(320, 240, 33.3), 30.0 + 5.0) << "a quarter of the pixels: 2.3 ms at 1/2";
  EXPECT_DOUBLE_EQ(costs.ns_per_pixel(640, 480, 100.0, 4), 16.0 + 5.0) << "never finer than requested";
  EXPECT_EQ(FixedCosts{}.ns_per_pixel(640, 480, 33.3), 0.0);
  EXPECT_DOUBLE_EQ(costs.plan_ns(640, 480).at(8), 6.0 * 640 * 480);
  // A frame blends into its own scale's cost; a scale not seen before takes it whole.
  costs.learn(8, 10.0, 7.0, 0.25);
  EXPECT_DOUBLE_EQ(costs.plan_ns_per_pixel.at(8), 7.0);
  EXPECT_DOUBLE_EQ(costs.plan_ns_per_pixel.at(4), 16.0);
  EXPECT_DOUBLE_EQ(costs.post_ns_per_pixel, 5.5);
  costs.learn(16, 3.0, 5.5, 0.25);
  EXPECT_DOUBLE_EQ(costs.plan_ns_per_pixel.at(16), 3.0);
  // The cost model shares the machine by these when a demand brings no cost of its own.
  CostModel model;
  model.fixed = costs;
  model.ns_per_ray = 0.0;
  SessionDemand d;
  d.width = 640;
  d.height = 480;
  d.deadline_ms = 100.0;
  EXPECT_NEAR(model.frame_ns(d), 640.0 * 480.0 * (30.0 + 5.5), 1.0);
  d.fixed_ns_per_pixel = 12.0;
  EXPECT_NEAR(model.frame_ns(d), 640.0 * 480.0 * 12.0, 1.0);
}

TEST(FrameSession, TheBaseLatticeGoesCoarseOnlyWithoutTimeForAQuarterOfIt) {
  // 400 lattice rays at 1 us each: a quarter is 100 us.
  EXPECT_FALSE(base_lattice_needs_coarse_look(400e3, 400, 1000.0)) << "time for all of it";
  EXPECT_FALSE(base_lattice_needs_coarse_look(100e3, 400, 1000.0)) << "a quarter: full look, cut by the clock";
  EXPECT_TRUE(base_lattice_needs_coarse_look(99e3, 400, 1000.0));
  EXPECT_TRUE(base_lattice_needs_coarse_look(-5e6, 400, 1000.0)) << "the plan ran past the stop";
  EXPECT_FALSE(base_lattice_needs_coarse_look(0.0, 0, 1000.0)) << "no lattice (all background)";
  EXPECT_TRUE(base_lattice_needs_coarse_look(100.0, 401, 0.0)) << "no cost learnt yet counts 1 ns a pixel";
}

TEST(FrameSession, NoTimeLeftStillSendsTheBaseLatticeCoarselyNotAnEmptyFrame) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 32));
  SteppingClock clock(1'000'000);  // every reading costs 1 ms: the 1 ms deadline is gone at once
  FrameSession session(scene, nullptr, shading_preset(ShadingPreset::SciVis), clock.source());
  FrameRequest req = pattern_request(64, 64, 1.0);
  req.camera = orbit_camera(scene->bounds(), Orbit{0.0f, 0.0f, 2.0f});
  req.arrival_ns = clock.t.load();
  const RenderedFrame f = session.render(req);
  EXPECT_TRUE(f.stats.coarse_base);
  EXPECT_TRUE(f.stats.missed);
  // The sphere covers about 40 of the 64 base-lattice pixels: a quarter of them is the least.
  EXPECT_GE(f.stats.pixels_traced, 10u) << "a quarter of the sphere's base lattice, whatever the clock says";
  EXPECT_EQ(f.stats.rays_this_frame, 0u) << "nothing at full quality: the queue has not moved";
  EXPECT_EQ(f.stats.rays.ao, 0u);
  EXPECT_GT(f.stats.rays.shadow, 0u) << "the coarse look keeps the session's shadows";
  // A session without shadows gets none in its coarse look either.
  ShadingSettings unshadowed = shading_preset(ShadingPreset::SciVis);
  unshadowed.shadows = false;
  FrameSession plain(scene, nullptr, unshadowed, clock.source());
  EXPECT_FALSE(plain.coarse_shading().shadows);
  EXPECT_EQ(plain.coarse_shading().ao_samples, 0);
  req.arrival_ns = clock.t.load();
  const RenderedFrame g = plain.render(req);
  EXPECT_TRUE(g.stats.coarse_base);
  EXPECT_EQ(g.stats.rays.shadow, 0u);
}

// Short of time, a stream's base lattice may trace into the reserve's margin; a still's
// (lattice_into_margin false) stops at the trace's stop, past the quarter that always goes.
TEST(FrameSession, ALatticeShortOfTimeUsesTheMarginOnlyWhereAllowed) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 32));
  auto traced = [&](bool into_margin, size_t least_part = 4) {
    ManualClock still;  // time stands still: the stop is before the trace, the bound after it
    SessionOptions opt;
    opt.initial_reserve_ns = 10'000'000;  // reserve 17.5 ms (unsettled margin), bound 10 ms
    opt.lattice_into_margin = into_margin;
    opt.least_lattice_part = least_part;
    FrameSession session(scene, nullptr, shading_preset(ShadingPreset::SciVis), still.source(), opt);
    FrameRequest req = pattern_request(64, 64, 12.0);
    req.camera = orbit_camera(scene->bounds(), Orbit{0.0f, 0.0f, 2.0f});
    const FrameStats st = session.render(req).stats;
    EXPECT_TRUE(st.coarse_base);
    return st.pixels_traced;
  };
  const size_t stream = traced(true), still = traced(false);
  EXPECT_GT(stream, still);
  EXPECT_GE(still, 10u) << "a quarter of the sphere's base lattice goes out whatever the clock says";
  const size_t sparse = traced(false, 16);
  EXPECT_LT(sparse, still) << "one point in 16, not 4";
  EXPECT_GE(sparse, 2u);
}

TEST(PostTraceReserve, AnotherSessionsMarginsApplyToTheSameMeasurements) {
  PostTraceReserve r(0, 0.5, 0);
  for (int i = 0; i < 40; ++i) r.record(4'000'000);
  EXPECT_EQ(r.reserve_ns(), 6'000'000);
  r.set_margins(1.0, 5'000'000);
  EXPECT_EQ(r.bound_ns(), 4'000'000);
  EXPECT_EQ(r.reserve_ns(), 9'000'000) << "the floor over a median's share";
  EXPECT_THROW(r.set_margins(-1.0, 0), std::invalid_argument);
}

// A session whose plan would run past the trace's stop plans the view without lines; one
// with time plans with them.
TEST(FrameSession, APlanThatRunsLateGoesWithoutTheLines) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 32));
  auto cache = std::make_shared<const FeatureCache>(build_feature_cache(scene->data()));
  FrameRequest req;
  req.width = 64;
  req.height = 64;
  req.mode = SamplingMode::Adaptive;
  req.encoding = ImageFormat::Png;
  req.camera = orbit_camera(scene->bounds(), Orbit{0.0f, 0.0f, 2.0f});
  ManualClock still;  // time stands still: always in time
  FrameSession on_time(scene, cache, shading_preset(ShadingPreset::Primary), still.source());
  req.deadline_ms = 1000.0;
  EXPECT_FALSE(on_time.render(req).stats.features_skipped);
  // Every reading costs 4 ms of a 20 ms deadline, 14 ms of it the first frame's reserve: the
  // stop has passed by the first question.
  SteppingClock slow(4'000'000);
  FrameSession late(scene, cache, shading_preset(ShadingPreset::Primary), slow.source());
  req.deadline_ms = 20.0;
  req.arrival_ns = slow.t.load();
  const RenderedFrame f = late.render(req);
  EXPECT_TRUE(f.stats.features_skipped);
  EXPECT_GT(f.stats.pixels_traced, 0u) << "still a frame";
}

TEST(FrameSession, ReactiveModeLowersA00WhenLateAndRaisesItWithHeadroom) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 32));
  FrameRequest req;
  req.width = 32;
  req.height = 32;
  req.mode = SamplingMode::Pattern;
  req.control = ControlMode::Reactive;
  req.camera = orbit_camera(scene->bounds(), Orbit{0.0f, 0.0f, 2.0f});
  req.encoding = ImageFormat::Png;
  const float start = req.settings.alpha.a00;
  {
    SteppingClock slow(5'000'000);  // every reading costs 5 ms: always late
    FrameSession session(scene, nullptr, shading_preset(ShadingPreset::Primary), slow.source());
    req.deadline_ms = 10.0;
    req.arrival_ns = slow.t.load();
    session.render(req);
    EXPECT_LT(session.reactive_a00(), start);
  }
  {
    SteppingClock fast(1);  // time barely moves: plenty of headroom
    FrameSession session(scene, nullptr, shading_preset(ShadingPreset::Primary), fast.source());
    req.deadline_ms = 1000.0;
    req.arrival_ns = fast.t.load();
    session.render(req);
    EXPECT_GT(session.reactive_a00(), start);
  }
}

TEST(FrameSession, RejectsBadRequests) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 16));
  FrameSession session(scene, nullptr, shading_preset(ShadingPreset::Primary));
  FrameRequest req;
  req.mode = SamplingMode::Pattern;
  req.deadline_ms = -1.0;
  EXPECT_THROW(session.render(req), std::invalid_argument);
  req.deadline_ms = 30.0;
  req.width = 0;
  EXPECT_THROW(session.render(req), std::invalid_argument);
  req.width = 64;
  req.camera.eye.x = NAN;
  EXPECT_THROW(session.render(req), CameraError);
}

TEST(StillQueue, RefusesAStillDueSoonerThatWouldMakeAnAdmittedOneLate) {
  StillQueue q;
  const auto a = q.admit(0, 30'000'000, 8e6, 12e6);
  ASSERT_TRUE(a.has_value());
  // Due at 25 it fits itself (8 of its own + 12 blocking), but it runs first: the still due
  // at 30 then has 8 of its own after 25 of this one's, 33 ms.
  EXPECT_FALSE(q.admit(0, 25'000'000, 8e6, 25e6).has_value());
  const auto b = q.admit(0, 25'000'000, 8e6, 20e6);  // 20 + 8 = 28: both fit
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(q.waiting(), 2u);
  q.release(*a);
  q.release(*b);
}

}  // namespace
}  // namespace hardline

#include "schedule/frame_scheduler.h"

namespace hardline {
namespace {

TEST(AdmissionControl, RefusesASessionBeyondCapacityAndAdmitsItWhenCapacityFrees) {
  CostModel model;
  model.fixed_ns_per_pixel = 10.0;
  model.ns_per_ray = 100.0;
  model.utilization = 0.8;
  AdmissionControl ac(model);
  SessionDemand d;  // 1024x768 at 30 fps: 786432 * (10 + 0.02 * 100) ns = 9.4 ms a frame, 28% of the machine
  d.min_ray_fraction = 0.02;
  EXPECT_TRUE(ac.admit(1, d).admitted);
  EXPECT_TRUE(ac.admit(2, d).admitted);
  const AdmissionDecision third = ac.admit(3, d);
  EXPECT_FALSE(third.admitted);
  EXPECT_NE(third.reason.find("capacity"), std::string::npos) << third.reason;
  EXPECT_NEAR(ac.load(), 2 * 30 * 9.437184e-3, 1e-6);
  ac.release(1);
  EXPECT_TRUE(ac.admit(3, d).admitted);
  SessionDemand huge = d;
  huge.deadline_ms = 5.0;  // a single frame cannot fit
  const AdmissionDecision no = ac.admit(4, huge);
  EXPECT_FALSE(no.admitted);
  EXPECT_NE(no.reason.find("deadline"), std::string::npos) << no.reason;
  SessionDemand bad = d;
  bad.fps = NAN;
  EXPECT_FALSE(ac.admit(5, bad).admitted);
}

// A session in a full-quality mode traces every pixel of every frame at its look's rays: it is
// admitted by that frame, which no coarser plan or lattice can shorten.
TEST(AdmissionControl, FullQualityFramesAndDearerPixelsAreReckonedAtTheirCost) {
  CostModel model;
  model.fixed_ns_per_pixel = 10.0;
  model.ns_per_ray = 100.0;
  AdmissionControl ac(model);
  SessionDemand d;  // 1024x768 at 30 fps adaptive: 786432 * (10 + 1/64 * 100) ns = 9.1 ms a frame
  EXPECT_TRUE(ac.admit(1, d).admitted);
  SessionDemand full = d;
  full.full_frames = true;  // 786432 * (10 + 100) ns = 86.5 ms, over 33.3
  const AdmissionDecision no = ac.admit(1, full);
  EXPECT_FALSE(no.admitted);
  EXPECT_NE(no.reason.find("full-quality frame needs at least 86.5 ms"), std::string::npos) << no.reason;
  EXPECT_NEAR(ac.load(), 30 * 786432 * (10 + 100.0 / 64) * 1e-9, 1e-6) << "the refusal keeps the admitted demand";
  full.fps = 2;
  full.deadline_ms = 500;
  EXPECT_TRUE(ac.admit(1, full).admitted);
  EXPECT_NEAR(ac.load(), 2 * 786432 * 110e-9, 1e-9);
  SessionDemand ao = d;  // 16 AO samples: 9 times the rays of a primary + shadow pixel
  ao.pixel_cost = 9.0;
  EXPECT_NEAR(model.frame_ns(ao), 786432 * (10 + 9 * 100.0 / 64), 1e-3);
  full.pixel_cost = 9.0;
  EXPECT_FALSE(ac.admit(1, full).admitted) << "0.71 s a frame is over 500 ms";
}

TEST(AdmissionControl, ALoneSessionMayUseTheWholeMachineButNotShareIt) {
  CostModel model;
  model.fixed_ns_per_pixel = 30.0;  // 640x480: 9.2 ms + rays a frame, ~85% of the machine at 90 fps
  model.ns_per_ray = 100.0;
  model.utilization = 0.75;
  AdmissionControl ac(model);
  SessionDemand d;
  d.width = 640;
  d.height = 480;
  d.fps = 90.0;
  d.deadline_ms = 1000.0 / 90.0;
  EXPECT_TRUE(ac.admit(1, d).admitted) << "over the sharing cap, but alone and within its deadline";
  EXPECT_FALSE(ac.admit(2, d).admitted);
  ac.release(1);
  EXPECT_TRUE(ac.admit(2, d).admitted);
}

// A session asking again (a new viewport or rate) fits beside the others, not beside itself;
// a refusal leaves what it was admitted with.
TEST(AdmissionControl, ASessionReadmittedIsReckonedBesideTheOthersOnly) {
  CostModel model;
  model.fixed_ns_per_pixel = 10.0;
  model.ns_per_ray = 100.0;
  model.utilization = 0.8;
  AdmissionControl ac(model);
  SessionDemand d;  // 28 % of the machine, as above
  d.min_ray_fraction = 0.02;
  ASSERT_TRUE(ac.admit(1, d).admitted);
  ASSERT_TRUE(ac.admit(2, d).admitted);
  EXPECT_TRUE(ac.admit(1, d).admitted) << "the same demand again: 56 %, not 85 %";
  SessionDemand faster = d;
  faster.fps = 60.0;  // 57 % beside the other's 28 %: over 80 %
  faster.deadline_ms = 1000.0 / 60.0;
  EXPECT_FALSE(ac.admit(1, faster).admitted);
  EXPECT_NEAR(ac.load(), 2 * 30 * 9.437184e-3, 1e-6) << "the refused change reserved nothing";
  ac.release(2);
  EXPECT_TRUE(ac.admit(1, faster).admitted) << "alone it may";
  EXPECT_NEAR(ac.load(), 60 * 9.437184e-3, 1e-6);
}

// A frame that does not fit its deadline planned at the requested scale, but does at the
// coarsest (where sessions go when planning eats the deadline), is admitted; sharing is
// still reckoned at the requested scale's cost.
TEST(AdmissionControl, AFrameThatFitsOnlyAtTheCoarsestPlanIsAdmittedAlone) {
  CostModel model;
  model.fixed_ns_per_pixel = 45.0;           // 1024x768: 35.4 ms + rays, over a 33.3 ms deadline
  model.coarsest_fixed_ns_per_pixel = 16.0;  // 12.6 ms + rays
  model.ns_per_ray = 500.0;                  // 1 % of the pixels: 3.9 ms
  AdmissionControl ac(model);
  SessionDemand d;  // 1024x768 at 30 fps
  d.min_ray_fraction = 0.01;
  const AdmissionDecision one = ac.admit(1, d);
  EXPECT_TRUE(one.admitted) << one.reason;
  const AdmissionDecision two = ac.admit(2, d);
  EXPECT_FALSE(two.admitted);
  EXPECT_NE(two.reason.find("capacity"), std::string::npos) << two.reason;
  SessionDemand fast = d;
  fast.fps = 90.0;
  fast.deadline_ms = 1000.0 / 90.0;  // 11.1 ms: not even the coarsest plan fits
  const AdmissionDecision no = ac.admit(3, fast);
  EXPECT_FALSE(no.admitted);
  EXPECT_NE(no.reason.find("needs at least 16.5 ms"), std::string::npos) << no.reason;
  // A scene measured apart brings its own coarsest cost.
  ac.release(1);
  SessionDemand heavy = d;
  heavy.coarsest_fixed_ns_per_pixel = 40.0;
  EXPECT_FALSE(ac.admit(4, heavy).admitted);
  // Without a ray share of its own, a frame's least is the base lattice the probe measured.
  SessionDemand base = d;
  base.min_ray_fraction = 0.0;
  CostModel sparse = model;
  sparse.base_ray_fraction = 0.004;  // a small object: most of the lattice is background
  EXPECT_NEAR(sparse.least_frame_ns(base), 786432.0 * (16.0 + 0.004 * 500.0), 1.0);
  // The least frame traces its lattice in the coarse look, where that cost is measured; the
  // shared cost keeps the full look's.
  sparse.coarse_ns_per_ray = 50.0;
  EXPECT_NEAR(sparse.least_frame_ns(base), 786432.0 * (16.0 + 0.004 * 50.0), 1.0);
  EXPECT_NEAR(sparse.frame_ns(base), 786432.0 * (45.0 + 0.004 * 500.0), 1.0);
  SessionDemand own = base;
  own.coarse_ns_per_ray = 100.0;  // a scene's own, where the server measured one
  EXPECT_NEAR(sparse.least_frame_ns(own), 786432.0 * (16.0 + 0.004 * 100.0), 1.0);
}

TEST(FrameScheduler, RunsQueuedFramesEarliestDueFirst) {
  FrameScheduler s;
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  std::vector<int> order;
  std::mutex m;
  auto first = s.submit(0, [open] { open.wait(); });  // holds the worker while we queue
  while (s.pending() != 0) std::this_thread::yield();
  std::vector<std::future<void>> done;
  for (auto [due, id] : {std::pair{300, 3}, std::pair{100, 1}, std::pair{200, 2}, std::pair{100, 4}})
    done.push_back(s.submit(due, [&, id = id] {
      std::lock_guard<std::mutex> lock(m);
      order.push_back(id);
    }));
  gate.set_value();
  first.get();
  for (auto& f : done) f.get();
  EXPECT_EQ(order, (std::vector<int>{1, 4, 2, 3}));  // by due time, FIFO among equals
}

TEST(FrameScheduler, TheRunningFrameYieldsWhenAWaitingOneMustStart) {
  FrameScheduler s;
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  EXPECT_EQ(s.yield_ns(), INT64_MAX);
  auto running = s.submit(500, [open] { open.wait(); }, 100, 50);  // 50 ns of work after a yield
  while (s.pending() != 0) std::this_thread::yield();
  EXPECT_EQ(s.yield_ns(), INT64_MAX);  // nobody waits
  auto later = s.submit(2000, [] {}, 300);
  EXPECT_EQ(s.yield_ns(), 2000 - 300 - 50);
  auto sooner = s.submit(1000, [] {}, 300);
  EXPECT_EQ(s.yield_ns(), 1000 - 300 - 50);  // the most urgent waiting frame decides
  gate.set_value();
  running.get();
  sooner.get();
  later.get();
  while (s.yield_ns() != INT64_MAX) std::this_thread::yield();  // the queue drained
}

TEST(FrameScheduler, WaitingFramesDueCloseTogetherMakeTheRunningOneYieldForAll) {
  ManualClock clock;  // at 0
  FrameScheduler s(clock.source());
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  auto running = s.submit(500, [open] { open.wait(); }, 100, 50);
  while (s.pending() != 0) std::this_thread::yield();
  // Four stills due 10 apart, each needing 300 and wanting 100 of tracing: they run one after
  // another, so the first must start by the last's due less all four frames' time.
  std::vector<std::future<void>> waiting;
  for (int k = 0; k < 4; ++k) waiting.push_back(s.submit(10000 + 10 * k, [] {}, 300, 0, 100));
  EXPECT_EQ(s.yield_ns(), 10030 - 4 * 400 - 50);
  // One due much later than the others stacks on nothing: its start is its own.
  waiting.push_back(s.submit(100000, [] {}, 300, 0, 100));
  EXPECT_EQ(s.yield_ns(), 10030 - 4 * 400 - 50);
  // Past the time their trace shares would need, their needs alone decide: the running frame
  // keeps the slack rather than yielding to frames that could not use it.
  clock.set(9000);
  waiting.push_back(s.submit(10040, [] {}, 300, 0, 100));
  EXPECT_EQ(s.yield_ns(), 10040 - 5 * 300 - 50);
  gate.set_value();
  running.get();
  for (auto& f : waiting) f.get();
  while (s.yield_ns() != INT64_MAX) std::this_thread::yield();
}

TEST(FrameScheduler, RunSoonerRunsTheWaitingJobsDueBeforeTheRunningOneInsideIt) {
  FrameScheduler s;
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  std::vector<std::string> order;  // only the worker thread appends
  bool ran = false;
  int64_t yield_inside = 0;
  auto outer = s.submit(1000, [&] {
    open.wait();
    order.push_back("outer starts");
    ran = s.run_sooner(1000, 300);
    order.push_back("outer ends");
  });
  while (s.pending() != 0) std::this_thread::yield();
  auto sooner = s.submit(500, [&] {
    yield_inside = s.yield_ns();  // the outer one counts as waiting, with 300 to do by 1000
    order.push_back("sooner");
  });
  auto later = s.submit(2000, [&] { order.push_back("later"); });
  gate.set_value();
  outer.get();
  sooner.get();
  later.get();
  EXPECT_TRUE(ran);
  EXPECT_EQ(order, (std::vector<std::string>{"outer starts", "sooner", "outer ends", "later"}));
  EXPECT_EQ(yield_inside, 1000 - 300) << "the frame run inside yields in time for the outer one's rest";
  EXPECT_FALSE(s.run_sooner(1000, 0)) << "nothing waits";
}

TEST_F(SphereFixture, TracingStopsClaimingAtTheYieldTimeAsAtTheBudget) {
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), 32, 32);
  std::vector<uint32_t> order(32 * 32);
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  SampleSet a(32, 32), b(32, 32);
  const Clock clock = [] { return int64_t(100); };
  std::atomic<int64_t> yield{50};
  DeadlineTraceOptions o;
  o.yield_ns = &yield;
  EXPECT_EQ(trace_until(ctx, order.data(), 0, order.size(), a, clock, 1000, o).end, 0u);
  yield = 1000;
  EXPECT_EQ(trace_until(ctx, order.data(), 0, order.size(), b, clock, 1000, o).end, order.size());
}

TEST(FrameScheduler, AJobThatThrowsFailsOnlyItsOwnFuture) {
  FrameScheduler s;
  auto bad = s.submit(1, [] { throw std::runtime_error("boom"); });
  auto good = s.submit(2, [] {});
  EXPECT_THROW(bad.get(), std::runtime_error);
  EXPECT_NO_THROW(good.get());
  s.stop();
  EXPECT_THROW(s.submit(3, [] {}), std::runtime_error);
}

// Stills are admitted by non-preemptive EDF: the stills due no later run first, one due later
// may already hold the machine, and what does not fit is refused instead of answered late.
TEST(StillQueue, AdmitsWhatFitsBeforeItsDeadlineBehindTheStillsWaiting) {
  StillQueue q;
  const auto a = q.admit(0, 30'000'000, 8e6, 12e6);  // alone: its least frame fits
  ASSERT_TRUE(a.has_value());
  EXPECT_FALSE(q.admit(0, 15'000'000, 8e6, 12e6).has_value())
      << "8 ms of its own after the 12 ms a later still may hold: 20 ms past a 15 ms due";
  const auto b = q.admit(0, 40'000'000, 8e6, 12e6);  // 12 ahead + 8 of its own
  ASSERT_TRUE(b.has_value());
  EXPECT_FALSE(q.admit(0, 30'000'000, 8e6, 12e6).has_value()) << "12 + 8 + 12 blocking is past 30";
  EXPECT_FALSE(q.admit(25'000'000, 40'000'000, 8e6, 12e6).has_value()) << "its own time has gone by waiting";
  EXPECT_EQ(q.waiting(), 2u);
  q.release(*a);
  q.release(*b);
  EXPECT_EQ(q.waiting(), 0u);
  EXPECT_TRUE(q.admit(0, 15'000'000, 8e6, 12e6).has_value()) << "alone again";
}

}  // namespace
}  // namespace hardline
