// The procedural builtin scenes: they load through load_scene like a file and pass validation.
#include <cmath>
#include <string>

#include <glm/geometric.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "scene/load_scene.h"

namespace hardline {
namespace {

TEST(BuiltinScenes, NamesListDefault) { EXPECT_EQ(builtin_scene_names(), std::vector<std::string>{"default"}); }

TEST(BuiltinScenes, DefaultLoadsAndValidates) {
  std::vector<std::string> steps;
  const SceneData d = load_scene("builtin:default", {}, [&](const LoadStep& s) { steps.push_back(s.name); });
  EXPECT_EQ(steps, (std::vector<std::string>{"generate", "validate"}));
  EXPECT_EQ(d.source, "builtin:default");
  ASSERT_GE(d.meshes.size(), 3u);
  int glass = 0;
  for (const Material& m : d.materials) {
    if (m.kind != MaterialKind::Glass) continue;
    ++glass;
    EXPECT_FLOAT_EQ(m.ior, 1.5f);
  }
  EXPECT_EQ(glass, 1);
  const Bounds b = d.bounds();
  ASSERT_FALSE(b.empty());
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(std::isfinite(b.lo[k]));
    EXPECT_TRUE(std::isfinite(b.hi[k]));
  }
  EXPECT_TRUE(std::isfinite(b.radius()));
  EXPECT_GT(b.radius(), 1.0f);
}

TEST(BuiltinScenes, KnotSizeAndGroundContact) {
  const SceneData d = builtin_scene("default");
  const TriangleMesh& knot = d.meshes.at(0);
  const TriangleMesh& ground = d.meshes.at(1);
  EXPECT_GE(knot.triangles.size(), 40000u);
  EXPECT_LE(knot.triangles.size(), 100000u);
  float lo = 1e30f, reach = 0.0f;
  for (const glm::vec3& p : knot.positions) {
    lo = std::fmin(lo, p.y);
    reach = std::fmax(reach, glm::length(glm::vec2(p.x, p.y)));
  }
  EXPECT_NEAR(reach, 1.1f, 0.15f);                 // knot radius about 1
  EXPECT_FLOAT_EQ(ground.positions.at(0).y, lo);  // the ground touches the knot's lowest point
  // The ground carries a checker texture through its UVs.
  const Material& gm = d.materials.at(ground.material);
  ASSERT_GE(gm.base_color_texture, 0);
  EXPECT_EQ(ground.uvs.size(), ground.positions.size());
  EXPECT_GT(d.textures.at(gm.base_color_texture).width, 0);
}

TEST(BuiltinScenes, NormalsAreUnitAndOutward) {
  const SceneData d = builtin_scene("default");
  for (const TriangleMesh& m : d.meshes) {
    ASSERT_EQ(m.normals.size(), m.positions.size()) << m.name;
    // Each face's geometric normal agrees with its corners' shading normals.
    size_t disagree = 0;
    for (const glm::uvec3& t : m.triangles) {
      const glm::vec3 g = glm::cross(m.positions[t.y] - m.positions[t.x], m.positions[t.z] - m.positions[t.x]);
      if (glm::dot(g, m.normals[t.x] + m.normals[t.y] + m.normals[t.z]) <= 0.0f) ++disagree;
    }
    EXPECT_EQ(disagree, 0u) << m.name;
    for (const glm::vec3& n : m.normals) ASSERT_NEAR(glm::length(n), 1.0f, 1e-4f) << m.name;
  }
}

TEST(BuiltinScenes, Deterministic) {
  const SceneData a = builtin_scene("default"), b = builtin_scene("default");
  ASSERT_EQ(a.meshes.size(), b.meshes.size());
  for (size_t i = 0; i < a.meshes.size(); ++i) {
    EXPECT_TRUE(a.meshes[i].positions == b.meshes[i].positions);
    EXPECT_TRUE(a.meshes[i].normals == b.meshes[i].normals);
    EXPECT_TRUE(a.meshes[i].triangles == b.meshes[i].triangles);
  }
}

TEST(BuiltinScenes, UnknownNameListsTheAvailableOnes) {
  try {
    builtin_scene("teapot");
    FAIL() << "no SceneError";
  } catch (const SceneError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("builtin:teapot"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("unknown builtin scene; available: default"));
  }
}

}  // namespace
}  // namespace hardline
