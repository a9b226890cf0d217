// Volumes: analytic volumes made here (a ball, a slab, an empty box), the .vdb
// loader on the shared CT scans, transfer functions, ray marching and the iso-surface
// feature mesh.
#include <cmath>
#include <fstream>
#include <memory>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "features/volume_isosurface.h"
#include "scene/load_scene.h"
#include "scene/scene.h"
#include "scene/volume.h"
#include "schedule/adaptive_frame.h"
#include "test_support.h"
#include "trace/render_full.h"
#include "trace/transfer_function.h"
#include "trace/volume_render.h"

namespace hardline {
namespace {

// n^3 samples, index (0,0,0) at the first sample, unit voxels; f(i, j, k) in index units.
template <class F>
std::shared_ptr<VolumeData> make_volume(int n, F f, float voxel = 1.0f) {
  auto v = std::make_shared<VolumeData>();
  v->name = "analytic";
  v->origin = glm::ivec3(0);
  v->dims = glm::ivec3(n);
  v->values.resize(size_t(n) * size_t(n) * size_t(n));
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) v->values[v->index(i, j, k)] = f(float(i), float(j), float(k));
  v->linear = glm::mat3(voxel);
  finish_volume(*v);
  // The analytic volumes are in [0, 1]; keep the transfer function's range at [0, 1] as the
  // shared CT scans have it, whatever the extremes of the samples.
  v->tf_lo = 0.0f;
  v->tf_hi = 1.0f;
  return v;
}

// A ball of density 1 with a one-voxel linear edge: the 0.5 level is exactly at radius r.
std::shared_ptr<VolumeData> make_ball(int n, float r) {
  const float c = 0.5f * float(n - 1);
  return make_volume(n, [&](float x, float y, float z) {
    const float d = glm::length(glm::vec3(x, y, z) - glm::vec3(c));
    return std::clamp(r - d + 0.5f, 0.0f, 1.0f);
  });
}

std::shared_ptr<const Scene> volume_scene(const EmbreeDevice& device, std::shared_ptr<const VolumeData> v) {
  SceneData data;
  data.source = "analytic volume";
  data.volume = std::move(v);
  validate_and_complete(data, LoadOptions{});
  return Scene::build(device, std::move(data));
}

TransferFunction step_tf(float opacity) {
  return TransferFunction({{0.0f, {1, 1, 1}, 0.0f}, {0.3f, {1, 1, 1}, 0.0f}, {0.4f, {1, 1, 1}, opacity},
                           {1.0f, {1, 1, 1}, opacity}},
                          "step");
}

TEST(VolumeIso, BallSurfaceLiesAtTheAnalyticRadius) {
  const float r = 12.0f;
  const auto ball = make_ball(40, r);
  const IsoSurface s = extract_isosurface(*ball, 0.5f);
  ASSERT_GT(s.triangles.size(), 500u);
  const glm::vec3 c(0.5f * 39.0f);
  double max_err = 0.0, sum = 0.0;
  for (const glm::vec3& p : s.positions) {
    const double e = std::abs(double(glm::length(p - c)) - double(r));
    max_err = std::max(max_err, e);
    sum += e;
  }
  EXPECT_LT(max_err, 0.15) << "trilinear level set of a radial ramp stays within a fraction of a voxel";
  EXPECT_LT(sum / double(s.positions.size()), 0.05);
  // Faces point out of the material.
  size_t outward = 0;
  for (const glm::uvec3& t : s.triangles) {
    const glm::vec3 a = s.positions[t.x], b = s.positions[t.y], d = s.positions[t.z];
    if (glm::dot(glm::cross(b - a, d - a), (a + b + d) / 3.0f - c) > 0.0f) ++outward;
  }
  EXPECT_EQ(outward, s.triangles.size());
}

TEST(VolumeIso, FeatureCacheFromTheHistogramPeak) {
  const auto ball = make_ball(48, 14.0f);
  const TransferFunction tf = step_tf(0.5f);
  const auto iso = choose_isovalues(*ball, tf);
  ASSERT_FALSE(iso.empty());
  EXPECT_NEAR(iso[0].peak, 1.0f, 0.01f) << "the ball's interior is the highest peak with opacity";
  EXPECT_GT(iso[0].isovalue, 0.3f);
  VolumeFeatureTimings t;
  const FeatureCache cache = build_volume_feature_cache(*ball, tf, {}, &t);
  EXPECT_GT(cache.mesh.face_count(), 500u);
  ASSERT_TRUE(cache.depth_scene);
  EXPECT_EQ(cache.depth_scene->triangle_count(), cache.mesh.face_count());
  // The coarse level for views planned at 1/8: a coarser extraction of the same iso-surface.
  VolumeFeatureOptions two_levels;
  two_levels.cache.coarse_faces = cache.mesh.face_count() / 5;
  const FeatureCache both = build_volume_feature_cache(*ball, tf, two_levels);
  ASSERT_NE(both.coarse, nullptr);
  EXPECT_LT(both.coarse->mesh.face_count(), both.mesh.face_count() / 2);
  EXPECT_GT(both.coarse->mesh.face_count(), 50u);
  EXPECT_EQ(both.coarse->coarse, nullptr);
  EXPECT_NEAR(both.coarse->mesh.radius, both.mesh.radius, 0.1f * both.mesh.radius);
  // A transparent transfer function over the ball's values gives no surface.
  const TransferFunction none({{0.0f, {1, 1, 1}, 0.0f}, {1.0f, {1, 1, 1}, 0.0f}}, "none");
  EXPECT_TRUE(choose_isovalues(*ball, none).empty());
  EXPECT_THROW(build_volume_feature_cache(*ball, none), FeatureError);
}

// Coverage walks the bricks: two dense corners make the occupied box the whole volume, but
// a ray between them through empty bricks meets none.
TEST(VolumeMarch, ARayCoversOnlyWhereItMeetsAnOccupiedBrick) {
  const auto corners = make_volume(33, [](float x, float y, float z) {
    return (x < 8 && y < 8 && z < 8) || (x >= 24 && y >= 24 && z >= 24) ? 1.0f : 0.0f;
  });
  const VolumeStyle style(step_tf(0.5f));
  const auto& occ = style.occupancy(corners);
  const glm::vec3 up(0.0f, 0.0f, 1.0f);
  float t0 = 0.0f, t1 = 0.0f;
  EXPECT_TRUE(volume_ray_box(*corners, occ, glm::vec3(20.0f, 4.0f, -5.0f), up, t0, t1)) << "inside the occupied box";
  EXPECT_FALSE(volume_ray_occupied(*corners, occ, glm::vec3(20.0f, 4.0f, -5.0f), up));
  EXPECT_TRUE(volume_ray_occupied(*corners, occ, glm::vec3(4.0f, 4.0f, -5.0f), up));
  EXPECT_TRUE(volume_ray_occupied(*corners, occ, glm::vec3(28.0f, 28.0f, 50.0f), -up)) << "from the far side";
  EXPECT_TRUE(volume_ray_occupied(*corners, occ, glm::vec3(-10.0f), glm::vec3(1.0f))) << "the diagonal, both corners";
  EXPECT_FALSE(volume_ray_occupied(*corners, occ, glm::vec3(60.0f, 4.0f, -5.0f), up)) << "outside the box";
  EXPECT_FALSE(volume_ray_occupied(*corners, occ, glm::vec3(4.0f, 4.0f, -5.0f), -up)) << "pointing away";
}

// Inside an occupied brick, a ray that passes only clear blocks meets nothing the march
// could see: it stays background, where the brick alone would cover it.
TEST(VolumeMarch, ARayPastASilhouetteWithinABrickIsNotCovered) {
  // Radius 10 about 23.5: the surface crosses x = 33.5, mid-brick (bricks of 8 from 0).
  const auto ball = make_ball(48, 10.0f);
  const TransferFunction tf = step_tf(0.5f);
  const VolumeStyle style(tf);
  VolumeStyleOptions longer;
  longer.step = 1.5f;  // no clear blocks: bricks alone
  const VolumeStyle coarse(tf, longer);
  const auto& occ = style.occupancy(ball);
  const auto& brick_only = coarse.occupancy(ball);
  ASSERT_FALSE(occ.clear_blocks.empty());
  ASSERT_TRUE(brick_only.clear_blocks.empty());
  const float c = 23.5f;
  const glm::vec3 up(0.0f, 0.0f, 1.0f);
  int seen = 0, covered_by_bricks_only = 0;
  for (float off = 0.0f; off <= 16.0f; off += 0.5f) {
    const glm::vec3 origin(c + off, c, -5.0f);
    const bool met = volume_ray_occupied(*ball, occ, origin, up);
    const glm::vec4 colour =
        march_volume(*ball, style, occ, origin, up, 0.0f, 1e30f, glm::vec3(0, 1, 0), ShadingSettings{});
    if (colour.a > 0.0f) {
      ++seen;
      EXPECT_TRUE(met) << "a ray that sees the ball is covered, offset " << off;
    }
    if (off >= 14.0f) {
      EXPECT_FALSE(met) << "four voxels past the surface, offset " << off;
    }
    if (!met && volume_ray_occupied(*ball, brick_only, origin, up)) ++covered_by_bricks_only;
  }
  EXPECT_GE(seen, 20);
  EXPECT_GE(covered_by_bricks_only, 4) << "the rays between 13 and 16 voxels out cross an occupied brick";
}

TEST(VolumeMarch, ConstantSlabFollowsBeerLambert) {
  const auto slab = make_volume(48, [](float, float, float) { return 0.6f; });
  for (float a : {0.02f, 0.1f}) {
    for (float step : {1.0f, 0.5f, 0.25f}) {
      VolumeStyleOptions o;
      o.step = step;
      o.termination = 1.0f;
      const VolumeStyle style(step_tf(a), o);
      const auto occ = style.occupancy(slab);
      ShadingSettings sh;
      // Along +z through the middle; the sample grid is anchored where the ray enters the box.
      const glm::vec3 origin(20.3f, 21.7f, -5.0f), dir(0.0f, 0.0f, 1.0f);
      const float t0 = 10.0f, length = 20.0f;
      const glm::vec4 c = march_volume(*slab, style, occ, origin, dir, t0, t0 + length, glm::vec3(0, 1, 0), sh);
      const double sigma = -std::log(1.0 - double(a));  // extinction per voxel
      EXPECT_NEAR(c.a, 1.0 - std::exp(-sigma * double(length)), 1e-4) << "a " << a << " step " << step;
    }
  }
}

// Pre-integration: through a linear ramp and a transfer function that steps from clear to
// opaque at one value, the opacity at step 1 follows the edge between the samples. Point
// sampling would move only when the edge passes a sample, in jumps of a whole voxel's
// opacity (0.016 here), the wood-grain rings of a bone surface.
TEST(VolumeMarch, PreintegrationFollowsAnEdgeBetweenSamples) {
  const int n = 48;
  const auto ramp = make_volume(n, [&](float, float, float z) { return z / float(n - 1); });
  const float a = 0.05f;
  for (int phase = 0; phase < 8; ++phase) {
    const float z_edge = 23.0f + float(phase) / 8.0f;  // in voxels along z
    const float u = z_edge / float(n - 1);
    const TransferFunction tf({{0.0f, {1, 1, 1}, 0.0f}, {u - 1e-4f, {1, 1, 1}, 0.0f}, {u + 1e-4f, {1, 1, 1}, a},
                               {1.0f, {1, 1, 1}, a}},
                              "edge");
    VolumeStyleOptions o;
    o.termination = 1.0f;
    const VolumeStyle style(tf, o);
    ShadingSettings sh;
    const glm::vec3 origin(20.3f, 21.7f, -5.0f), dir(0.0f, 0.0f, 1.0f);
    const glm::vec4 c = march_volume(*ramp, style, style.occupancy(ramp), origin, dir, 0.0f, 1e30f,
                                     glm::vec3(0, 1, 0), sh);
    // Samples sit at z = k + 0.5 (k >= 0), each step integrating the voxel before it: the
    // march covers z up to the last sample, 46.5.
    const double expected = 1.0 - std::pow(1.0 - double(a), 46.5 - double(z_edge));
    EXPECT_NEAR(c.a, expected, 0.003) << "edge at z " << z_edge;
  }
}

TEST(VolumeMarch, EmptyVolumeRendersBackgroundWithNoWork) {
  const EmbreeDevice device;
  const auto empty = make_volume(32, [](float, float, float) { return 0.0f; });
  EXPECT_EQ(empty->active_voxels, 0u);
  const auto scene = volume_scene(device, empty);
  ShadingSettings sh = shading_preset(ShadingPreset::Fast);
  const Camera cam = orbit_camera(scene->bounds(), Orbit{});
  const TraceContext ctx(*scene, cam, sh, 64, 48);
  ImageRGBf img;
  render_full(ctx, img);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x)
      for (int ch = 0; ch < 3; ++ch) ASSERT_EQ(img.pixel(x, y)[ch], (&sh.background.x)[ch]);
  // The adaptive path sees only background: no ray at all.
  AdaptiveSettings as;
  as.mode = SamplingMode::Pattern;
  const AdaptiveFrame f = render_adaptive(ctx, cam, nullptr, as);
  EXPECT_EQ(f.rays.primary, 0u);
  uint64_t samples = 0;
  const auto& style = volume_style_of(sh);
  march_volume(*empty, style, style.occupancy(empty), cam.eye, cam.target - cam.eye, 0.0f, 1e30f,
               glm::vec3(0, 1, 0), sh, &samples);
  EXPECT_EQ(samples, 0u);
}

// Skipping jumps empty bricks, leaves out the steps that end in clear 2^3 blocks and (on
// AVX2 machines) passes over clear steps eight at a time; all of it must give the image
// plain, one-step-at-a-time marching gives, for a transfer function that rises with the
// value and for a band (clear on both sides, where a step's two ends can be clear and the
// values between them not), from views along every octant and along the index axes.
TEST(VolumeMarch, SkippingMatchesPlainMarching) {
  const EmbreeDevice device;
  // Two small balls far apart in a big box: most bricks are empty.
  const auto v = make_volume(96, [](float x, float y, float z) {
    const float d1 = glm::length(glm::vec3(x, y, z) - glm::vec3(25, 30, 40));
    const float d2 = glm::length(glm::vec3(x, y, z) - glm::vec3(70, 60, 55));
    return std::clamp(std::max(9.0f - d1, 13.0f - d2) * 0.3f, 0.0f, 1.0f);
  });
  const auto scene = volume_scene(device, v);
  const TransferFunction rising({{0.0f, {0.2f, 0.4f, 0.9f}, 0.0f}, {0.2f, {0.2f, 0.4f, 0.9f}, 0.0f},
                                 {0.6f, {0.9f, 0.8f, 0.3f}, 0.3f}, {1.0f, {1, 1, 1}, 0.8f}},
                                "rising");
  const TransferFunction band({{0.0f, {1, 1, 1}, 0.0f}, {0.35f, {1, 1, 1}, 0.0f}, {0.4f, {0.9f, 0.5f, 0.2f}, 0.6f},
                               {0.45f, {1, 1, 1}, 0.0f}, {1.0f, {1, 1, 1}, 0.0f}},
                              "band");
  const Orbit views[] = {{35.0f, 25.0f, 1.8f}, {215.0f, -40.0f, 1.8f}, {0.0f, 0.0f, 1.8f}, {90.0f, 89.0f, 1.8f}};
  for (const TransferFunction* tf : {&rising, &band})
    for (const Orbit& view : views) {
      ShadingSettings sh = shading_preset(ShadingPreset::Fast);
      const Camera cam = orbit_camera(scene->bounds(), view);
      ImageRGBf img[2];
      uint64_t samples[2] = {0, 0};
      for (int s = 0; s < 2; ++s) {
        VolumeStyleOptions o;
        o.skip_empty = s == 0;
        sh.volume = std::make_shared<const VolumeStyle>(*tf, o);
        const TraceContext ctx(*scene, cam, sh, 96, 72);
        render_full(ctx, img[s]);
        const auto& occ = sh.volume->occupancy(v);
        if (s == 0) {
          EXPECT_FALSE(occ.clear_blocks.empty()) << "a one-voxel step uses the clear blocks";
        }
        for (int y = 0; y < 72; y += 3)
          for (int x = 0; x < 96; x += 3)
            march_volume(*v, *sh.volume, occ, ctx.rays.origin, ctx.rays.direction(x + 0.5f, y + 0.5f), 0.0f, 1e30f,
                         ctx.light, sh, &samples[s]);
      }
      double max_diff = 0.0, covered = 0.0;
      for (int y = 0; y < 72; ++y)
        for (int x = 0; x < 96; ++x)
          for (int ch = 0; ch < 3; ++ch) {
            max_diff = std::max(max_diff, double(std::abs(img[0].pixel(x, y)[ch] - img[1].pixel(x, y)[ch])));
            covered += std::abs(img[0].pixel(x, y)[ch] - (&sh.background.x)[ch]) > 1e-3f ? 1 : 0;
          }
      const std::string what = tf->name() + " from azimuth " + std::to_string(view.azimuth_deg);
      EXPECT_GT(covered, 100.0) << "the balls are in view: " << what;
      EXPECT_LT(max_diff, 1e-5) << what;
      EXPECT_LT(double(samples[0]), 0.5 * double(samples[1])) << "skipping takes far fewer samples: " << what;
    }
}

// Skipping against plain marching on sparse random volumes whose values touch the faces:
// sizes down to 2 samples a side, anisotropic and rotated voxels, steps of a voxel and
// less, rays along the index axes through half-voxel points (ending exactly on a face) and
// in every direction. Coverage must never drop a ray that sees something.
TEST(VolumeMarch, SkippingMatchesPlainMarchingOnRandomVolumes) {
  const TransferFunction band({{0.0f, {1, 1, 1}, 0.0f}, {0.55f, {1, 1, 1}, 0.0f}, {0.6f, {0.9f, 0.5f, 0.2f}, 0.6f},
                               {0.65f, {1, 1, 1}, 0.0f}, {1.0f, {1, 1, 1}, 0.0f}},
                              "band");
  const float c = std::cos(0.5f), sn = std::sin(0.5f);
  const glm::mat3 transforms[] = {
      glm::mat3(1.0f), glm::mat3(glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), glm::vec3(0, 0, 2.5f)),
      glm::mat3(glm::vec3(c, sn, 0), glm::vec3(-sn, c, 0), glm::vec3(0, 0, 1)) *
          glm::mat3(glm::vec3(1, 0, 0), glm::vec3(0, 1.3f, 0), glm::vec3(0, 0, 1))};
  const glm::ivec3 sizes[] = {glm::ivec3(2), glm::ivec3(3), glm::ivec3(2, 9, 3), glm::ivec3(17), glm::ivec3(33, 17, 9),
                              glm::ivec3(24)};
  uint32_t state = 7u;
  const auto rnd = [&state] {
    state = state * 1664525u + 1013904223u;
    return float(state >> 8) / float(1u << 24);
  };
  ShadingSettings sh;
  int cases = 0;
  for (const glm::mat3& linear : transforms)
    for (const glm::ivec3& n : sizes)
      for (float step : {1.0f, 0.7071f, 0.5f}) {
        auto v = std::make_shared<VolumeData>();
        v->dims = n;
        v->values.resize(size_t(n.x) * size_t(n.y) * size_t(n.z));
        // A few values in the tiny volumes, sparse ones in the others (whose bricks and
        // blocks then have clear ones to skip).
        const float empty = v->values.size() < 100 ? 0.5f : 0.99f;
        for (float& x : v->values) x = rnd() < empty ? 0.0f : rnd();
        v->linear = linear;
        finish_volume(*v);
        v->tf_lo = 0.0f;
        v->tf_hi = 1.0f;
        VolumeStyleOptions skip;
        skip.termination = 1.0f;
        skip.step = step;
        VolumeStyleOptions plain = skip;
        plain.skip_empty = false;
        const VolumeStyle a(band, skip), b(band, plain);
        const auto& occ_a = a.occupancy(v);
        const auto& occ_b = b.occupancy(v);
        const glm::vec3 extent(n - glm::ivec3(1));
        double max_diff = 0.0;
        int missed = 0;
        for (int r = 0; r < 600; ++r) {
          glm::vec3 dir(0.0f);
          if (r % 3 == 0) {
            dir[(r / 3) % 3] = (r & 8) ? 1.0f : -1.0f;
          } else {
            dir = glm::normalize(glm::vec3(rnd() - 0.5f, rnd() - 0.5f, rnd() - 0.5f));
            if (r % 3 == 1) dir[r % 2] = 0.0f;
          }
          glm::vec3 target(rnd() * extent.x, rnd() * extent.y, rnd() * extent.z);
          if (r % 3 == 0) target = glm::round(target * 2.0f) / 2.0f;
          const glm::vec3 origin = linear * target - dir * 300.0f;
          const glm::vec4 ca = march_volume(*v, a, occ_a, origin, dir, 0.0f, 1e30f, glm::vec3(0, 1, 0), sh);
          const glm::vec4 cb = march_volume(*v, b, occ_b, origin, dir, 0.0f, 1e30f, glm::vec3(0, 1, 0), sh);
          for (int ch = 0; ch < 4; ++ch) max_diff = std::max(max_diff, double(std::abs(ca[ch] - cb[ch])));
          if (cb.a > 0.0f && !volume_ray_occupied(*v, occ_a, origin, dir)) ++missed;
        }
        const std::string what = "dims " + std::to_string(n.x) + "x" + std::to_string(n.y) + "x" + std::to_string(n.z) +
                                 " step " + std::to_string(step) + " transform " + std::to_string(&linear - transforms);
        EXPECT_LT(max_diff, 1e-5) << what;
        EXPECT_EQ(missed, 0) << "rays that see opacity but count as background: " << what;
        ++cases;
      }
  EXPECT_EQ(cases, 54);
}

// A ray's last sample can sit exactly on the face where it leaves the brick grid: voxels
// 2.5 long along z put samples 0.4 apart there, and 23 / 0.4 - 0.5 is whole, so the last
// one lands on z = 0, beyond the last brick's exit. Skipping must sample it as plain
// marching does.
TEST(VolumeMarch, TheLastSampleOnTheVolumesFaceIsMarched) {
  for (int n : {2, 24}) {
    auto v = std::make_shared<VolumeData>();
    v->dims = glm::ivec3(n);
    v->values.assign(size_t(n) * size_t(n) * size_t(n), 0.0f);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) v->values[v->index(i, j, 0)] = 0.6f;  // the z = 0 layer only
    v->linear = glm::mat3(glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), glm::vec3(0, 0, 2.5f));
    finish_volume(*v);
    v->tf_lo = 0.0f;
    v->tf_hi = 1.0f;
    const TransferFunction band({{0.0f, {1, 1, 1}, 0.0f}, {0.55f, {1, 1, 1}, 0.0f}, {0.6f, {1, 1, 1}, 0.6f},
                                 {0.65f, {1, 1, 1}, 0.0f}, {1.0f, {1, 1, 1}, 0.0f}},
                                "band");
    VolumeStyleOptions skip;
    skip.termination = 1.0f;
    VolumeStyleOptions plain = skip;
    plain.skip_empty = false;
    const VolumeStyle a(band, skip), b(band, plain);
    ShadingSettings sh;
    const float mid = 0.5f * float(n - 1) + 0.25f;
    const glm::vec3 origin(mid, mid, 2.5f * float(n - 1) + 10.0f), down(0.0f, 0.0f, -1.0f);
    const glm::vec4 ca = march_volume(*v, a, a.occupancy(v), origin, down, 0.0f, 1e30f, glm::vec3(0, 1, 0), sh);
    const glm::vec4 cb = march_volume(*v, b, b.occupancy(v), origin, down, 0.0f, 1e30f, glm::vec3(0, 1, 0), sh);
    EXPECT_GT(cb.a, 0.05f) << "plain marching sees the layer, " << n << "^3";
    EXPECT_NEAR(ca.a, cb.a, 1e-6f) << n << "^3";
  }
}

// The bricks' and step blocks' ranges (computed separably at load) against the definition:
// min and max over the samples from n c - 1 to n c + n + 1 on each axis (n = 8 and 2),
// clamped to the volume.
TEST(VolumeScene, BrickAndStepBlockRangesCoverTheirNeighbourhood) {
  uint32_t state = 99u;
  const auto rnd = [&state] {
    state = state * 1664525u + 1013904223u;
    return float(state >> 8) / float(1u << 24);
  };
  for (const glm::ivec3 n : {glm::ivec3(2), glm::ivec3(3, 5, 2), glm::ivec3(17, 10, 7), glm::ivec3(20, 26, 18)}) {
    auto v = std::make_shared<VolumeData>();
    v->dims = n;
    v->values.resize(size_t(n.x) * size_t(n.y) * size_t(n.z));
    for (float& x : v->values) x = rnd();
    finish_volume(*v, false);
    const auto check = [&](int side, const glm::ivec3& count, const std::vector<float>& lo, const std::vector<float>& hi) {
      ASSERT_EQ(lo.size(), size_t(count.x) * size_t(count.y) * size_t(count.z));
      for (int cz = 0; cz < count.z; ++cz)
        for (int cy = 0; cy < count.y; ++cy)
          for (int cx = 0; cx < count.x; ++cx) {
            float mn = 1e30f, mx = -1e30f;
            for (int k = std::max(0, side * cz - 1); k <= std::min(n.z - 1, side * cz + side + 1); ++k)
              for (int j = std::max(0, side * cy - 1); j <= std::min(n.y - 1, side * cy + side + 1); ++j)
                for (int i = std::max(0, side * cx - 1); i <= std::min(n.x - 1, side * cx + side + 1); ++i) {
                  mn = std::min(mn, v->at(i, j, k));
                  mx = std::max(mx, v->at(i, j, k));
                }
            const size_t c = (size_t(cz) * size_t(count.y) + size_t(cy)) * size_t(count.x) + size_t(cx);
            ASSERT_EQ(lo[c], mn) << "side " << side << ": " << cx << " " << cy << " " << cz;
            ASSERT_EQ(hi[c], mx) << "side " << side << ": " << cx << " " << cy << " " << cz;
          }
    };
    check(kStepBlock, v->step_blocks, v->step_block_min, v->step_block_max);
    check(kBrickSize, v->bricks, v->brick_min, v->brick_max);
  }
}

// A direction of zero, one too small to move in float, or NaN meets nothing and returns.
TEST(VolumeMarch, DegenerateDirectionsReturnAtOnce) {
  const auto v = make_volume(33, [](float x, float y, float) { return x > 28 || y > 28 ? 0.6f : 0.0f; });
  const VolumeStyle style(step_tf(0.5f));
  const auto& occ = style.occupancy(v);
  ShadingSettings sh;
  for (const glm::vec3 dir : {glm::vec3(0.0f), glm::vec3(std::nanf(""), 0.0f, 0.0f), glm::vec3(0.0f, 1e-39f, 0.0f)}) {
    EXPECT_FALSE(volume_ray_occupied(*v, occ, glm::vec3(5.5f), dir));
    const glm::vec4 c = march_volume(*v, style, occ, glm::vec3(5.5f), dir, 0.0f, 1e30f, glm::vec3(0, 1, 0), sh);
    EXPECT_EQ(c.a, 0.0f);
  }
  EXPECT_EQ(march_volume(*v, style, occ, glm::vec3(std::nanf("")), glm::vec3(1, 0, 0), 0.0f, 1e30f, glm::vec3(0, 1, 0), sh).a,
            0.0f);
}

// Inside the clear blocks of a ball's band, not even the bricks are empty: the blocks alone
// leave out most samples there, and a step longer than a voxel gets no blocks at all.
TEST(VolumeMarch, ClearBlocksLeaveOutStepsInsideOccupiedBricks) {
  const auto ball = make_ball(48, 18.0f);
  const TransferFunction edge({{0.0f, {1, 1, 1}, 0.0f}, {0.4f, {1, 1, 1}, 0.0f}, {0.5f, {1, 1, 1}, 0.2f},
                               {0.6f, {1, 1, 1}, 0.0f}, {1.0f, {1, 1, 1}, 0.0f}},
                              "shell");
  VolumeStyleOptions o;
  o.termination = 1.0f;
  const VolumeStyle style(edge, o);
  const auto& occ = style.occupancy(ball);
  ASSERT_FALSE(occ.clear_blocks.empty());
  VolumeStyleOptions plain_options = o;
  plain_options.skip_empty = false;
  const VolumeStyle plain(edge, plain_options);
  ShadingSettings sh;
  // Through the centre: the inside of the shell is clear, its bricks are not all empty.
  const glm::vec3 origin(23.2f, 23.7f, -5.0f), dir(0.0f, 0.0f, 1.0f);
  uint64_t skipped = 0, marched = 0;
  const glm::vec4 a = march_volume(*ball, style, occ, origin, dir, 0.0f, 1e30f, glm::vec3(0, 1, 0), sh, &skipped);
  const glm::vec4 b = march_volume(*ball, plain, plain.occupancy(ball), origin, dir, 0.0f, 1e30f, glm::vec3(0, 1, 0),
                                   sh, &marched);
  EXPECT_GT(a.a, 0.05f) << "the ray crosses the shell twice";
  for (int c = 0; c < 4; ++c) EXPECT_NEAR(a[c], b[c], 1e-6f);
  EXPECT_LT(double(skipped), 0.5 * double(marched));
  VolumeStyleOptions longer = o;
  longer.step = 1.5f;
  EXPECT_TRUE(VolumeStyle(edge, longer).occupancy(ball).clear_blocks.empty());
}

// The gradient reads 32 samples once where it can: it must equal the central differences of
// the trilinear field everywhere, at the box's faces (where the field is clamped) too, and be
// exact on a linear field.
TEST(VolumeMarch, GradientIsTheCentralDifferenceOfTheSamples) {
  uint32_t state = 12345u;
  const auto rnd = [&state] {
    state = state * 1664525u + 1013904223u;
    return float(state >> 8) / float(1u << 24);
  };
  const auto noisy = make_volume(12, [&](float, float, float) { return rnd(); });
  for (int n = 0; n < 2000; ++n) {
    const glm::vec3 q(rnd() * 11.0f, rnd() * 11.0f, rnd() * 11.0f);
    const glm::vec3 g = volume_gradient(*noisy, q);
    for (int a = 0; a < 3; ++a) {
      glm::vec3 e(0.0f);
      e[a] = 1.0f;
      EXPECT_NEAR(g[a], sample_volume(*noisy, q + e) - sample_volume(*noisy, q - e), 2e-6f) << "axis " << a;
    }
  }
  const auto linear = make_volume(12, [](float x, float y, float z) { return 0.01f * x + 0.02f * y - 0.03f * z + 0.5f; });
  const glm::vec3 g = volume_gradient(*linear, glm::vec3(5.3f, 4.6f, 6.1f));
  EXPECT_NEAR(g.x, 0.02f, 1e-6f);
  EXPECT_NEAR(g.y, 0.04f, 1e-6f);
  EXPECT_NEAR(g.z, -0.06f, 1e-6f);
}

TEST(VolumeScene, MeshAndVolumeBoundsAndValidation) {
  SceneData data;
  data.source = "no triangles, no volume";
  EXPECT_THROW(validate_and_complete(data, LoadOptions{}), SceneError);
  data.volume = make_ball(16, 5.0f);
  EXPECT_NO_THROW(validate_and_complete(data, LoadOptions{}));
  const Bounds b = data.bounds();
  EXPECT_FLOAT_EQ(b.lo.x, 0.0f);
  EXPECT_FLOAT_EQ(b.hi.x, 15.0f);
}

TEST(TransferFunction, ParsesValidatesAndNamesPresets) {
  const TransferFunction tf = parse_transfer_function(
      R"({"name": "t", "points": [{"value": 0, "color": [0, 0, 0], "opacity": 0},
                                  [0.5, 1, 0.5, 0, 0.4], {"value": 1, "color": [1, 1, 1], "opacity": 1}]})");
  EXPECT_EQ(tf.name(), "t");
  EXPECT_NEAR(tf.eval(0.25f).a, 0.2f, 1e-6f);
  EXPECT_NEAR(tf.eval(0.75f).r, 1.0f, 1e-6f);
  EXPECT_NEAR(tf.lookup(0.25f).a, 0.2f, 1e-3f);
  EXPECT_EQ(tf.max_opacity(0.0f, 0.0f), 0.0f);
  EXPECT_GT(tf.max_opacity(0.0f, 0.01f), 0.0f);
  const TransferFunction again = parse_transfer_function(tf.to_json());
  EXPECT_EQ(again.points().size(), 3u);
  EXPECT_THROW(parse_transfer_function("{"), TransferFunctionError);
  EXPECT_THROW(parse_transfer_function(R"({"points": []})"), TransferFunctionError);
  EXPECT_THROW(parse_transfer_function(R"({"points": [[0.5,1,1,1,0.1],[0.4,1,1,1,0.1]]})"), TransferFunctionError);
  EXPECT_THROW(parse_transfer_function(R"({"points": [[1.5,1,1,1,0.1]]})"), TransferFunctionError);
  EXPECT_THROW(parse_transfer_function(R"({"points": [{"value": 0.5, "opacity": 2}]})"), TransferFunctionError);
  EXPECT_THROW(parse_transfer_function(R"({"points": [{"value": 0.5, "opacty": 0.2}]})"), TransferFunctionError);
  for (const std::string& name : transfer_function_preset_names()) {
    EXPECT_EQ(load_transfer_function(name).name(), name);
    EXPECT_EQ(parse_transfer_function("{\"preset\": \"" + name + "\"}").name(), name);
  }
  EXPECT_THROW(load_transfer_function("ct-nothing"), TransferFunctionError);
}

TEST(VolumeLoad, BadFilesGiveClearErrors) {
  test::ScratchDir dir("volume_load");
  EXPECT_THROW(load_scene(dir.file("missing.vdb")), SceneError);
  test::write_text(dir.file("garbage.vdb"), "this is not an OpenVDB file at all");
  try {
    load_scene(dir.file("garbage.vdb"));
    FAIL() << "garbage loaded";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("garbage.vdb"), std::string::npos) << e.what();
  }
}

TEST(VolumeLoad, SharedEngineScan) {
  const std::string path = test::shared_data("volumes/ct_engine.vdb");
  if (path.empty()) GTEST_SKIP() << "shared data not present";
  const SceneData data = load_scene(path);
  ASSERT_TRUE(data.volume);
  const VolumeData& v = *data.volume;
  EXPECT_EQ(v.name, "density");
  EXPECT_EQ(v.active_voxels, 1'597'380u);  // data/README.md
  uint64_t sum = 0;
  for (uint64_t h : v.histogram) sum += h;
  EXPECT_EQ(sum, v.active_voxels);
  EXPECT_NEAR(v.value_max, 1.0f, 1e-6f);
  EXPECT_NEAR(v.value_min, 1.0f / 255.0f, 1e-4f);
  // Active bbox [51,31,0]-[195,233,108] plus one voxel of padding, unit spacing.
  EXPECT_EQ(v.origin, glm::ivec3(50, 30, -1));
  EXPECT_EQ(v.dims, glm::ivec3(147, 205, 111));
  EXPECT_NEAR(data.bounds().hi.x, 196.0f, 1e-4f);
}

}  // namespace
}  // namespace hardline

namespace hardline {
namespace {

TEST(VolumeFeatures, TransferFunctionChangeRebuildsWithoutDroppingAFrame) {
  const EmbreeDevice device;
  // Two nested shells: a low-density ball with a dense core, so two transfer functions
  // pick different iso-surfaces.
  const auto v = make_volume(64, [](float x, float y, float z) {
    const float d = glm::length(glm::vec3(x, y, z) - glm::vec3(31.5f));
    return std::clamp(24.0f - d, 0.0f, 1.0f) * 0.3f + std::clamp(10.0f - d, 0.0f, 1.0f) * 0.7f;
  });
  const auto scene = volume_scene(device, v);
  const TransferFunction outer({{0.0f, {1, 1, 1}, 0.0f}, {0.1f, {1, 1, 1}, 0.0f}, {0.2f, {1, 1, 1}, 0.5f},
                                {1.0f, {1, 1, 1}, 0.5f}},
                               "outer");
  const TransferFunction inner({{0.0f, {1, 1, 1}, 0.0f}, {0.6f, {1, 1, 1}, 0.0f}, {0.7f, {1, 1, 1}, 0.8f},
                                {1.0f, {1, 1, 1}, 0.8f}},
                               "inner");
  VolumeFeatureUpdater updater(v);
  updater.set_transfer_function(outer);
  ASSERT_TRUE(updater.wait_idle(60000));
  ASSERT_EQ(updater.last_error(), "");
  const auto first = updater.current();
  ASSERT_TRUE(first);
  const float r_first = glm::length(first->mesh.positions[0] - glm::vec3(31.5f));
  EXPECT_NEAR(r_first, 23.5f, 1.5f);

  ShadingSettings sh = shading_preset(ShadingPreset::Fast);
  sh.volume = std::make_shared<const VolumeStyle>(inner);
  const Camera cam = orbit_camera(scene->bounds(), Orbit{});
  const TraceContext ctx(*scene, cam, sh, 64, 48);
  AdaptiveSettings as;
  as.mode = SamplingMode::Adaptive;
  updater.set_transfer_function(inner);
  // Frames keep coming while the rebuild runs, each with the features it finds.
  int frames = 0, with_old = 0;
  const uint64_t gen = updater.generation();
  while (updater.generation() == gen && frames < 100000) {
    const auto cache = updater.current();
    ASSERT_TRUE(cache);
    const AdaptiveFrame f = render_adaptive(ctx, cam, cache.get(), as);
    EXPECT_GT(f.pixels_traced, 0u);
    ++frames;
    with_old += cache == first ? 1 : 0;
  }
  ASSERT_TRUE(updater.wait_idle(60000));
  EXPECT_GE(frames, 1);
  EXPECT_EQ(with_old, frames) << "until the rebuild completes, frames use the previous features";
  const auto second = updater.current();
  ASSERT_NE(second, first);
  EXPECT_NEAR(glm::length(second->mesh.positions[0] - glm::vec3(31.5f)), 9.5f, 1.5f);
  const AdaptiveFrame f = render_adaptive(ctx, cam, second.get(), as);
  EXPECT_GT(f.visible_segments, 0u);
}

}  // namespace
}  // namespace hardline
