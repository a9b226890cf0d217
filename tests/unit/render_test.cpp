#include <array>
#include <cmath>
#include <set>
#include <cstring>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "scene/load_scene.h"
#include "scene/scene.h"
#include "trace/ray_packet.h"
#include "trace/render_full.h"
#include "trace_scenes.h"

namespace hardline {
namespace {

struct FullFrame {
  ImageRGBf image;
  RayCounters rays;
};

size_t covered_pixels(const ImageRGBf& img, const glm::vec3& bg) {
  size_t n = 0;
  for (size_t i = 0; i < img.rgb.size(); i += 3)
    if (img.rgb[i] != bg.x || img.rgb[i + 1] != bg.y || img.rgb[i + 2] != bg.z) ++n;
  return n;
}

TEST(RenderFull, UnitSphereCoversTheAnalyticDiskArea) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 512));
  Camera camera;
  camera.eye = {0.0f, 0.0f, 4.0f};
  camera.target = {0.0f, 0.0f, 0.0f};
  camera.vfov_deg = 40.0f;
  const int w = 640, h = 480;
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), w, h);
  FullFrame frame;
  frame.rays = render_full(ctx, frame.image);
  // The silhouette of a sphere on the optical axis is a circle of angular radius asin(r/d).
  const double tan_edge = std::tan(std::asin(1.0 / 4.0));
  const double radius_px = tan_edge / std::tan(glm::radians(20.0)) * (h / 2.0);
  const double analytic = M_PI * radius_px * radius_px;
  const double covered = double(covered_pixels(frame.image, ctx.shading.background));
  EXPECT_NEAR(covered / analytic, 1.0, 0.01) << covered << " vs " << analytic;
  EXPECT_EQ(frame.rays.primary, uint64_t(w) * uint64_t(h));
  EXPECT_EQ(frame.rays.total(), frame.rays.primary);  // primary preset casts nothing else
}

TEST(RenderFull, SameFrameTwiceIsBitIdenticalWhateverTheThreadCount) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  const Camera camera = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 2.2f});
  ShadingSettings s = shading_preset(ShadingPreset::SciVis);
  s.ao_samples = 4;
  const TraceContext ctx(*scene, camera, s, 96, 64);
  FullFrame a, b;
  a.rays = render_full(ctx, a.image);
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    b.rays = render_full(ctx, b.image);
  }
  ASSERT_EQ(a.image.rgb.size(), b.image.rgb.size());
  EXPECT_TRUE(a.image.rgb == b.image.rgb);
  EXPECT_EQ(a.rays.total(), b.rays.total());
  EXPECT_GT(a.rays.ao, 0u);
  EXPECT_GT(a.rays.shadow, 0u);
  EXPECT_GT(a.rays.secondary, 0u);  // the glass sphere is in view
}

TEST(RenderFull, AmbientOcclusionDarkensACreaseAndCountsItsRays) {
  // Two quads at right angles: AO near the inner corner must be lower than far from it.
  SceneData data;
  data.source = "test:crease";
  data.materials.push_back(Material{});
  data.meshes.push_back(test::quad_z(0.0f, 1.0f, 0));
  TriangleMesh wall = test::quad_z(0.0f, 1.0f, 0);
  for (auto& p : wall.positions) p = {p.x, -1.0f, p.y + 1.0f};  // the plane y = -1, z in [0, 2]
  for (auto& n : wall.normals) n = {0.0f, 1.0f, 0.0f};
  data.meshes.push_back(wall);
  EmbreeDevice device;
  auto scene = Scene::build(device, std::move(data));
  Camera camera;
  camera.eye = {0.0f, 0.0f, 3.0f};
  camera.target = {0.0f, 0.0f, 0.0f};
  camera.vfov_deg = 30.0f;
  ShadingSettings s = shading_preset(ShadingPreset::SciVis);
  s.shadows = false;
  s.specular = false;
  s.ao_samples = 64;
  s.ao_distance = 1.0f;
  const TraceContext ctx(*scene, camera, s, 64, 64);
  FullFrame f;
  f.rays = render_full(ctx, f.image);
  const float near_crease = f.image.pixel(32, 62)[0], far = f.image.pixel(32, 2)[0];
  EXPECT_LT(near_crease, far);
  EXPECT_EQ(f.rays.ao % 64u, 0u);
}

TEST(RenderFull, GlassSphereShowsWhatIsBehindItThroughItsCentre) {
  // Normal incidence does not bend a ray, so the centre pixel sees the red wall behind.
  SceneData data;
  data.source = "test:glass";
  Material red;
  red.base_color = {1.0f, 0.0f, 0.0f};
  Material glass;
  glass.kind = MaterialKind::Glass;
  glass.base_color = {1.0f, 1.0f, 1.0f};
  data.materials = {red, glass};
  data.meshes.push_back(test::quad_z(-3.0f, 10.0f, 0));
  data.meshes.push_back(test::uv_sphere({0.0f, 0.0f, 0.0f}, 1.0f, 128, 1));
  EmbreeDevice device;
  auto scene = Scene::build(device, std::move(data));
  Camera camera;
  camera.eye = {0.0f, 0.0f, 5.0f};
  camera.target = {0.0f, 0.0f, 0.0f};
  ShadingSettings s = shading_preset(ShadingPreset::SciVis);
  s.ao_samples = 0;
  s.light_direction = {0.0f, 0.0f, 1.0f};
  const TraceContext ctx(*scene, camera, s, 33, 33);
  FullFrame f;
  f.rays = render_full(ctx, f.image);
  const float* c = f.image.pixel(16, 16);
  EXPECT_GT(c[0], 0.5f);
  EXPECT_LT(c[1], 0.05f);
  EXPECT_GT(f.rays.secondary, 0u);
  s.bounces = 0;  // with no bounces the glass shows the background instead
  FullFrame g;
  g.rays = render_full(TraceContext(*scene, camera, s, 33, 33), g.image);
  EXPECT_FLOAT_EQ(g.image.pixel(16, 16)[0], s.background.x);
}

TEST(RenderFull, RejectsBadSettings) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 16));
  ShadingSettings s;
  s.ao_samples = -1;
  EXPECT_THROW(TraceContext(*scene, Camera{}, s, 8, 8), std::invalid_argument);
  s = ShadingSettings{};
  s.bounces = 1000;
  EXPECT_THROW(TraceContext(*scene, Camera{}, s, 8, 8), std::invalid_argument);
  Camera nan_camera;
  nan_camera.eye.x = NAN;
  EXPECT_THROW(TraceContext(*scene, nan_camera, ShadingSettings{}, 8, 8), CameraError);
}

// Off lanes of a 16-wide packet hold whatever was there before (NaN here); disable_lane makes
// them inert on every ISA, including AVX2, where Embree ignores the valid mask, and
// intersect16/occluded16 (two 8-wide halves there) answer only the lanes that are on.
TEST(RayPacket, DisabledLanesAreNeitherTracedNorChecked) {
  EmbreeDevice device;
  auto scene = Scene::build(device, test::single_sphere_scene(1.0f, 64));
  alignas(64) RTCRayHit16 rh;
  std::memset(&rh, 0xff, sizeof(rh));  // all NaN
  alignas(64) int valid[16];
  for (int i = 0; i < 16; ++i) {
    const bool on = i < 3 || i == 9;
    valid[i] = on ? -1 : 0;
    if (!on) {
      disable_lane(rh, i);
      continue;
    }
    rh.ray.org_x[i] = 0.05f * float(i); rh.ray.org_y[i] = 0.0f; rh.ray.org_z[i] = 4.0f;
    rh.ray.dir_x[i] = 0.0f; rh.ray.dir_y[i] = 0.0f; rh.ray.dir_z[i] = -1.0f;
    rh.ray.tnear[i] = 0.0f; rh.ray.tfar[i] = 100.0f; rh.ray.time[i] = 0.0f; rh.ray.mask[i] = ~0u;
    rh.ray.id[i] = unsigned(i); rh.ray.flags[i] = 0;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID; rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  RTCIntersectContext ic;
  rtcInitIntersectContext(&ic);
  intersect16(*scene, valid, &ic, rh);
  for (int i = 0; i < 16; ++i) {
    if (!valid[i]) {
      EXPECT_EQ(rh.hit.geomID[i], RTC_INVALID_GEOMETRY_ID) << "lane " << i;
      continue;
    }
    EXPECT_NE(rh.hit.geomID[i], RTC_INVALID_GEOMETRY_ID) << "lane " << i;
    const float x = 0.05f * float(i);  // the unit sphere's near side (tessellated: within 1 %)
    EXPECT_NEAR(rh.ray.tfar[i], 4.0f - std::sqrt(1.0f - x * x), 0.03f) << "lane " << i;
  }
  // The same for occlusion rays, whose results are tfar = -inf where blocked.
  alignas(64) RTCRay16 sr;
  std::memset(&sr, 0xff, sizeof(sr));
  for (int i = 0; i < 16; ++i) {
    disable_lane(sr, i);
    if (valid[i]) { sr.org_z[i] = 4.0f; sr.dir_z[i] = -1.0f; sr.tnear[i] = 0.0f; sr.tfar[i] = 100.0f; sr.mask[i] = ~0u; }
  }
  occluded16(*scene, valid, &ic, sr);
  for (int i = 0; i < 16; ++i) {
    if (valid[i]) {
      EXPECT_LT(sr.tfar[i], 0.0f) << "lane " << i;
    } else {
      EXPECT_EQ(sr.tfar[i], 0.0f) << "lane " << i;
    }
  }
}


// Samples past the first: the N-sample image is the mean of N passes at sample_index 0..N-1,
// its first pass the one-sample image bit for bit, and the same at any thread count.
TEST(RenderAccumulated, IsTheMeanOfItsPassesAndOneSampleIsTheFullRender) {
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene("builtin:default"));
  const Camera cam = orbit_camera(scene->bounds(), Orbit{30.0f, 25.0f, 1.6f});
  ShadingSettings look = shading_preset(ShadingPreset::SciVis);
  look.ao_samples = 2;
  const TraceContext ctx(*scene, cam, look, 64, 48);
  ImageRGBf one, full;
  render_accumulated(ctx, 1, one);
  render_full(ctx, full);
  EXPECT_TRUE(one.rgb == full.rgb);
  std::vector<double> mean(full.rgb.size(), 0.0);
  for (uint32_t k = 0; k < 4; ++k) {
    TraceContext pass_ctx = ctx;
    pass_ctx.sample_index = k;
    ImageRGBf pass;
    render_full(pass_ctx, pass);
    if (k == 1) EXPECT_FALSE(pass.rgb == full.rgb) << "a later sample moves in the pixel and casts other AO rays";
    for (size_t i = 0; i < mean.size(); ++i) mean[i] += double(pass.rgb[i]) / 4.0;
  }
  std::vector<ImageRGBf> four;
  for (int threads : {1, 2, 4}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
    four.emplace_back();
    const RayCounters rays = render_accumulated(ctx, 4, four.back());
    EXPECT_EQ(rays.primary, 4u * 64u * 48u);
  }
  EXPECT_TRUE(four[1].rgb == four[0].rgb && four[2].rgb == four[0].rgb);
  for (size_t i = 0; i < mean.size(); ++i) ASSERT_NEAR(four[0].rgb[i], mean[i], 1e-6) << i;
  EXPECT_THROW(render_accumulated(ctx, 0, one), std::invalid_argument);
}

// One sample a pixel: every pixel of a flat lit quad on the background is one of two
// colours (aliased edges); 16 samples: the pixels its edges cross take colours between.
TEST(RenderAccumulated, SamplesAcrossThePixelAntialiasEdges) {
  EmbreeDevice device;
  SceneData data;
  data.source = "test:quad";
  data.materials.push_back(Material{});
  data.meshes.push_back(test::quad_z(0.0f, 1.0f, 0));
  auto scene = Scene::build(device, std::move(data));
  Camera cam;
  cam.eye = {0.3f, 0.2f, 4.0f};
  cam.target = {0.0f, 0.0f, 0.0f};
  cam.up = glm::normalize(glm::vec3(0.3f, 1.0f, 0.0f));  // edges at an angle to the pixel grid
  const TraceContext ctx(*scene, cam, shading_preset(ShadingPreset::Primary), 64, 64);
  auto colours = [](const ImageRGBf& img) {
    std::set<std::array<float, 3>> seen;
    for (size_t i = 0; i < img.rgb.size(); i += 3) seen.insert({img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]});
    return seen.size();
  };
  ImageRGBf one, sixteen;
  render_accumulated(ctx, 1, one);
  render_accumulated(ctx, 16, sixteen);
  EXPECT_EQ(colours(one), 2u) << "the quad's Lambert colour and the background";
  // Coverage in sixteenths: up to 17 colours, the two plus 15 mixtures.
  EXPECT_GT(colours(sixteen), 10u) << "edge pixels partly covered";
  EXPECT_LE(colours(sixteen), 17u);
}

}  // namespace
}  // namespace hardline
