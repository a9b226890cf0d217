// View-dependent lines (contours, suggestive contours, highlights), visibility and
// silhouettes on analytic shapes meshed here.
#include <cmath>
#include <vector>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "analytic_meshes.h"
#include "features/curvature.h"
#include "features/view_independent.h"
#include "features/view_lines.h"
#include "features/visibility.h"
#include "scene/scene.h"

namespace hardline {
namespace {

constexpr float kPi = 3.14159265358979f;

TEST(FeaturesTypes, ParseNamesAndRejectUnknown) {
  EXPECT_EQ(parse_feature_types("contours"), bit(FeatureType::Contour));
  EXPECT_EQ(parse_feature_types("ridges, valleys"), bit(FeatureType::Ridge) | bit(FeatureType::Valley));
  EXPECT_EQ(parse_feature_types("all"), kAllFeatureTypes);
  EXPECT_EQ(parse_feature_types("contours,silhouettes,suggestive,highlights,ridges,valleys"), kAllFeatureTypes);
  EXPECT_THROW(parse_feature_types("contours,ridgez"), FeatureError);
  EXPECT_THROW(parse_feature_types(""), FeatureError);
  try {
    parse_feature_types("bogus");
  } catch (const FeatureError& e) {
    EXPECT_NE(std::string(e.what()).find("bogus"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("suggestive"), std::string::npos);
  }
}

TEST(FeaturesMesh, EmptyMeshIsRefused) {
  EXPECT_THROW(make_feature_mesh({}, {}), FeatureError);
  EXPECT_THROW(make_feature_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 5}}), FeatureError);
  SceneData empty;
  empty.source = "empty.ply";
  EXPECT_THROW(build_feature_cache(empty), FeatureError);
}

TEST(FeaturesMesh, WeldJoinsSeams) {
  std::vector<glm::vec3> p = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  std::vector<glm::uvec3> f = {{0, 1, 2}, {3, 5, 4}};
  weld_positions(p, f);
  EXPECT_EQ(p.size(), 4u);
  EXPECT_EQ(f[1], glm::uvec3(1, 3, 2));
}

// Camera at distance `dist` on +z looking at the origin.
Camera front_camera(float dist, float fov = 40.0f) {
  Camera c;
  c.eye = {0.0f, 0.0f, dist};
  c.target = {0.0f, 0.0f, 0.0f};
  c.up = {0.0f, 1.0f, 0.0f};
  c.vfov_deg = fov;
  return c;
}

TEST(FeaturesContours, SphereContourProjectsToTheAnalyticCircle) {
  const float r = 1.0f, dist = 4.0f;
  const int W = 800, H = 600;
  const FeatureMesh m = icosphere({0, 0, 0}, r, 6);
  const CurvatureField c = compute_curvature(m);
  const Camera cam = front_camera(dist);
  ViewScratch scratch;
  FeatureLines lines;
  extract_view_lines(m, c, cam.eye, bit(FeatureType::Contour), LineThresholds{}, scratch, lines);
  ASSERT_GT(lines.count_of(FeatureType::Contour), 500u);
  const ScreenProjection proj(cam, W, H);
  const float radius_px = std::tan(std::asin(r / dist)) / std::tan(0.5f * 40.0f * kPi / 180.0f) * 0.5f * float(H);
  std::vector<int> covered(360, 0);
  for (const LineSegment& s : lines.segments)
    for (float t : {0.0f, 0.25f, 0.5f, 0.75f, 1.0f}) {
      const glm::vec3 p = s.a + t * (s.b - s.a);
      glm::vec2 px;
      float depth;
      ASSERT_TRUE(proj.project(p, px, depth));
      const glm::vec2 d = px - glm::vec2(0.5f * W, 0.5f * H);
      EXPECT_NEAR(glm::length(d), radius_px, 1.0f);
      covered[std::min(359, int((std::atan2(d.y, d.x) + kPi) / (2 * kPi) * 360.0f))] = 1;
    }
  int n = 0;
  for (int v : covered) n += v;
  EXPECT_EQ(n, 360) << "the contour closes around the sphere";
}

TEST(FeaturesSuggestive, SphereHasNoSuggestiveContoursOrHighlights) {
  const FeatureMesh m = icosphere({0, 0, 0}, 1.0f, 5);
  const CurvatureField c = compute_curvature(m);
  ViewScratch scratch;
  for (const glm::vec3 eye : {glm::vec3(0, 0, 4), glm::vec3(3, 2, 1), glm::vec3(-1.5f, 0.2f, -2.0f)}) {
    FeatureLines lines;
    extract_view_lines(m, c, eye, bit(FeatureType::Suggestive) | bit(FeatureType::Highlight), LineThresholds{},
                       scratch, lines);
    EXPECT_EQ(lines.count_of(FeatureType::Suggestive), 0u);
    EXPECT_EQ(lines.count_of(FeatureType::Highlight), 0u);
  }
}

// z = a sin x: k = a sin x / s^3 along e_x = (1, 0, a cos x) / s, s = sqrt(1 + a^2 cos^2 x),
// and 0 along y. Radial curvature and its derivative along w, analytically.
struct SineField {
  float a = 1.0f;
  glm::vec3 eye{-4.0f, 0.5f, 9.0f};  // x = pi faces it, x = 3 pi does not
  float kr(float x, float y) const {  // normal curvature in the direction of w
    const float s = std::sqrt(1 + a * a * std::cos(x) * std::cos(x));
    const float k = a * std::sin(x) / (s * s * s);
    const glm::vec3 p(x, y, a * std::sin(x));
    const glm::vec3 n = glm::vec3(-a * std::cos(x), 0, 1) / s;
    const glm::vec3 v = glm::normalize(eye - p);
    const glm::vec3 w = v - glm::dot(v, n) * n;
    const glm::vec3 ex = glm::vec3(1, 0, a * std::cos(x)) / s;
    const float cw = glm::dot(glm::normalize(w), ex);
    return k * cw * cw;
  }
  glm::vec3 w_hat(float x, float y) const {
    const float s = std::sqrt(1 + a * a * std::cos(x) * std::cos(x));
    const glm::vec3 n = glm::vec3(-a * std::cos(x), 0, 1) / s;
    const glm::vec3 v = glm::normalize(eye - glm::vec3(x, y, a * std::sin(x)));
    return glm::normalize(v - glm::dot(v, n) * n);
  }
  float dw_kr(float x, float y) const {
    const glm::vec3 w = w_hat(x, y);
    const float h = 1e-3f;  // w's (x, y) part moves along the surface to first order
    return (kr(x + h * w.x, y + h * w.y) - kr(x - h * w.x, y - h * w.y)) / (2 * h);
  }
};

TEST(FeaturesSuggestive, SineHeightFieldLinesWhereKrIsZeroAndDwKrPositive) {
  const SineField sf;
  const FeatureMesh m =
      height_field([&](float x, float) { return sf.a * std::sin(x); }, {0.0f, -2.0f}, {4 * kPi, 2.0f}, 400, 100);
  const CurvatureField c = compute_curvature(m);
  // kr = 0 on the lines x = k pi; which are suggestive contours (D_w kr > 0) and which
  // highlights (D_w kr < 0) depends on the view: decide it analytically, front faces only.
  auto front = [&](float x) {
    const glm::vec3 n = glm::normalize(glm::vec3(-sf.a * std::cos(x), 0, 1));
    return glm::dot(n, sf.eye - glm::vec3(x, 0, sf.a * std::sin(x))) > 0.0f;
  };
  std::vector<int> sc_lines, sh_lines;
  for (int k = 1; k <= 3; ++k) {
    if (!front(float(k) * kPi)) continue;
    (sf.dw_kr(float(k) * kPi, 0.0f) > 0.0f ? sc_lines : sh_lines).push_back(k);
  }
  ASSERT_FALSE(sc_lines.empty());
  ASSERT_FALSE(sh_lines.empty());
  for (float thresh : {0.0f, LineThresholds{}.suggestive}) {
    LineThresholds th;
    th.suggestive = th.highlight = thresh;
    ViewScratch scratch;
    FeatureLines lines;
    extract_view_lines(m, c, sf.eye, bit(FeatureType::Suggestive) | bit(FeatureType::Highlight), th, scratch, lines);
    for (FeatureType type : {FeatureType::Suggestive, FeatureType::Highlight}) {
      const std::vector<int>& expected = type == FeatureType::Suggestive ? sc_lines : sh_lines;
      std::vector<int> covered(40 * 4, 0);
      for (const LineSegment& s : lines.segments) {
        if (s.type != type) continue;
        for (const glm::vec3& p : {s.a, s.b}) {
          const float k = std::round(p.x / kPi);
          EXPECT_NEAR(p.x, k * kPi, 0.03f) << to_string(type) << " off kr = 0 at x=" << p.x;
          const float dw = sf.dw_kr(k * kPi, p.y);
          EXPECT_TRUE(type == FeatureType::Suggestive ? dw > 0.0f : dw < 0.0f)
              << to_string(type) << " with D_w kr = " << dw << " at x=" << p.x << " y=" << p.y;
          if (std::fabs(p.y) < 1.9f && k >= 0 && k <= 3)
            covered[int(k) * 40 + std::min(39, int((p.y + 1.9f) / 3.8f * 40.0f))] = 1;
        }
      }
      if (thresh > 0.0f) continue;  // the thresholds may trim weak parts; without them the lines are whole
      for (int k : expected) {
        int n = 0;
        for (int i = 0; i < 40; ++i) n += covered[k * 40 + i];
        EXPECT_GE(n, 38) << to_string(type) << " cover " << n << "/40 of x = " << k << " pi";
      }
    }
  }
}

TEST(FeaturesLines, ExtractionIsDeterministic) {
  const FeatureMesh m = torus(1.0f, 0.35f, 64, 128);
  const CurvatureField c = compute_curvature(m);
  ViewScratch s1, s2;
  FeatureLines a, b;
  extract_view_lines(m, c, {2.0f, 1.5f, 2.5f}, kAllFeatureTypes, LineThresholds{}, s1, a);
  extract_view_lines(m, c, {2.0f, 1.5f, 2.5f}, kAllFeatureTypes, LineThresholds{}, s2, b);
  ASSERT_EQ(a.segments.size(), b.segments.size());
  for (size_t i = 0; i < a.segments.size(); ++i) {
    EXPECT_EQ(a.segments[i].a, b.segments[i].a);
    EXPECT_EQ(a.segments[i].b, b.segments[i].b);
  }
  EXPECT_GT(a.count_of(FeatureType::Contour), 100u);
}

float total_length(const FeatureLines& lines, FeatureType type) {
  float len = 0.0f;
  for (const LineSegment& s : lines.segments)
    if (s.type == type) len += glm::length(s.b - s.a);
  return len;
}

TEST(FeaturesVisibility, SphereAloneIsAllSilhouette) {
  EmbreeDevice device;
  const FeatureMesh m = icosphere({0, 0, 0}, 1.0f, 5);
  auto scene = Scene::build(device, scene_from_feature_mesh(m, "sphere"));
  const FeatureCache cache = build_feature_cache(m);
  const Camera cam = front_camera(4.0f);
  ViewScratch scratch;
  FeatureLines lines;
  view_lines(cache, cam.eye, kAllFeatureTypes, scratch, lines);
  const float all = total_length(lines, FeatureType::Contour);
  for (int mode = 0; mode < 2; ++mode) {
    const FeatureLines vis =
        mode == 0 ? visible_lines(*scene, cam, 640, 480, lines, kAllFeatureTypes)
                  : visible_lines(cast_depth_buffer(*scene, cam, 640, 480), cam, lines, kAllFeatureTypes,
                                  scene->bounds().radius());
    EXPECT_NEAR(total_length(vis, FeatureType::Contour), all, 0.02f * all) << "mode " << mode;
    EXPECT_NEAR(total_length(vis, FeatureType::Silhouette), all, 0.02f * all) << "mode " << mode;
  }
}

// Coverage by occlusion rays is the depth pass's, pixel for pixel, ragged tiles included.
TEST(FeaturesVisibility, TheCoverageBufferCoversWhatTheDepthBufferHits) {
  EmbreeDevice device;
  SceneData data = scene_from_feature_mesh(icosphere({0, 0, 0}, 1.0f, 4), "ball");
  data.meshes.push_back(scene_from_feature_mesh(icosphere({1.2f, 0.3f, 0.5f}, 0.5f, 3), "small").meshes[0]);
  auto scene = Scene::build(device, std::move(data));
  for (const float distance : {3.0f, 6.0f})
    for (const auto& [w, h] : {std::pair{128, 96}, {67, 41}}) {
      const Camera cam = front_camera(distance);
      const DepthBuffer depth = cast_depth_buffer(*scene, cam, w, h), coverage = cast_coverage_buffer(*scene, cam, w, h);
      ASSERT_EQ(coverage.depth.size(), depth.depth.size());
      size_t hits = 0;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          ASSERT_EQ(coverage.background(x, y), depth.background(x, y)) << x << "," << y;
          hits += depth.background(x, y) ? 0 : 1;
        }
      EXPECT_GT(hits, 0u);
      EXPECT_LT(hits, size_t(w) * size_t(h));
    }
}

TEST(FeaturesVisibility, HiddenLinesAreRemovedAndBackgroundMakesSilhouettes) {
  EmbreeDevice device;
  const FeatureMesh ball = icosphere({0, 0, 0}, 1.0f, 5);
  // An occluder in front of the ball's right edge, and a wall behind everything.
  const FeatureMesh occluder = icosphere({0.9f, 0.0f, 2.0f}, 0.4f, 4);
  SceneData data = scene_from_feature_mesh(ball, "ball");
  data.meshes.push_back(scene_from_feature_mesh(occluder, "occluder").meshes[0]);
  const Camera cam = front_camera(5.0f);
  const int W = 640, H = 480;
  const ScreenProjection proj(cam, W, H);
  glm::vec2 occ_px;
  float depth;
  proj.project({0.9f, 0.0f, 2.0f}, occ_px, depth);
  // Radius on screen of the occluder (tangent cone from the eye).
  const float occ_r = std::tan(std::asin(0.4f / glm::length(cam.eye - glm::vec3(0.9f, 0.0f, 2.0f)))) /
                      std::tan(20.0f * kPi / 180.0f) * 0.5f * float(H);

  const FeatureCache cache = build_feature_cache(ball);
  ViewScratch scratch;
  FeatureLines lines;
  view_lines(cache, cam.eye, bit(FeatureType::Contour) | bit(FeatureType::Silhouette), scratch, lines);

  auto scene = Scene::build(device, data);
  const FeatureLines vis = visible_lines(*scene, cam, W, H, lines, kAllFeatureTypes);
  for (const LineSegment& s : vis.segments) {
    glm::vec2 a;
    proj.project(0.5f * (s.a + s.b), a, depth);
    EXPECT_GT(glm::length(a - occ_px), occ_r * 0.97f - 2.0f) << "a visible piece lies behind the occluder";
  }
  EXPECT_GT(total_length(vis, FeatureType::Contour), 0.8f * total_length(lines, FeatureType::Contour));
  EXPECT_LT(total_length(vis, FeatureType::Contour), 0.97f * total_length(lines, FeatureType::Contour));

  // With a wall right behind the ball nothing is next to background: no silhouettes.
  std::vector<glm::vec3> wp = {{-5, -5, -1.2f}, {5, -5, -1.2f}, {5, 5, -1.2f}, {-5, 5, -1.2f}};
  std::vector<glm::uvec3> wf = {{0, 1, 2}, {0, 2, 3}};
  data.meshes.push_back(scene_from_feature_mesh(make_feature_mesh(wp, wf), "wall").meshes[0]);
  auto walled = Scene::build(device, data);
  const FeatureLines vis2 = visible_lines(*walled, cam, W, H, lines, kAllFeatureTypes);
  EXPECT_GT(vis2.count_of(FeatureType::Contour), 100u);
  EXPECT_EQ(vis2.count_of(FeatureType::Silhouette), 0u);
  EXPECT_GT(vis.count_of(FeatureType::Silhouette), 100u);
}

// Views planned at 1/8 draw the coarse level: the same silhouette from a quarter of the faces.
TEST(FeatureCache, ACoarseLevelForCoarsePlansDrawsTheSameContour) {
  const FeatureMesh m = torus(1.0f, 0.35f, 48, 96);  // 9216 faces
  FeatureCacheOptions options;
  options.prep.target_faces = 20000;  // more than the mesh has: the mesh as it is
  options.coarse_faces = 2000;
  const FeatureCache cache = build_feature_cache(m, options);
  ASSERT_NE(cache.coarse, nullptr);
  EXPECT_LE(cache.coarse->mesh.face_count(), 2000u);
  EXPECT_EQ(cache.coarse->coarse, nullptr);  // one level down only
  EXPECT_EQ(&view_lines_cache(cache, kCoarseLinesScale), cache.coarse.get());
  EXPECT_EQ(&view_lines_cache(cache, kCoarseLinesScale / 2), &cache);
  const Camera cam = front_camera(4.0f);
  ViewScratch scratch;
  FeatureLines fine, coarse;
  view_lines(cache, cam.eye, bit(FeatureType::Contour), scratch, fine);
  view_lines(*cache.coarse, cam.eye, bit(FeatureType::Contour), scratch, coarse);
  const float lf = total_length(fine, FeatureType::Contour), lc = total_length(coarse, FeatureType::Contour);
  ASSERT_GT(lf, 0.0f);
  EXPECT_NEAR(lc / lf, 1.0f, 0.1f);
  EXPECT_LT(coarse.segments.size(), fine.segments.size());
  // A mesh no larger than twice the coarse level keeps no second level.
  options.coarse_faces = 5000;
  const FeatureCache small = build_feature_cache(m, options);
  EXPECT_EQ(small.coarse, nullptr);
  EXPECT_EQ(&view_lines_cache(small, kCoarseLinesScale), &small);
  // Nor a mesh kept as it is at any size (--feature-faces 0): its decimation could take seconds.
  options.coarse_faces = 2000;
  options.prep.target_faces = 0;
  EXPECT_EQ(build_feature_cache(m, options).coarse, nullptr);
}

}  // namespace
}  // namespace hardline
