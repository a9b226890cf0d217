#include <cmath>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>

#include "trace/optics.h"

namespace hardline {
namespace {

TEST(Optics, RefractionObeysSnellsLaw) {
  const glm::vec3 n{0.0f, 1.0f, 0.0f};
  for (float deg : {0.0f, 10.0f, 30.0f, 60.0f, 85.0f}) {
    const float a = glm::radians(deg);
    const glm::vec3 d{std::sin(a), -std::cos(a), 0.0f};
    glm::vec3 t;
    ASSERT_TRUE(refract_dir(d, n, 1.0f / 1.5f, t)) << deg;
    EXPECT_NEAR(glm::length(t), 1.0f, 1e-5f);
    const float sin_t = std::sqrt(1.0f - t.y * t.y);
    EXPECT_NEAR(1.0f * std::sin(a), 1.5f * sin_t, 1e-5f) << deg;  // n1 sin(i) = n2 sin(t)
    EXPECT_LT(t.y, 0.0f);                                          // continues through the surface
    EXPECT_GE(t.x * d.x, 0.0f);                                    // stays in the plane of incidence
  }
}

TEST(Optics, TotalInternalReflectionBeyondCriticalAngle) {
  const glm::vec3 n{0.0f, 1.0f, 0.0f};
  const float critical = std::asin(1.0f / 1.5f);  // 41.8 degrees, glass to air
  glm::vec3 t;
  const float below = critical - 0.01f, above = critical + 0.01f;
  EXPECT_TRUE(refract_dir({std::sin(below), -std::cos(below), 0.0f}, n, 1.5f, t));
  EXPECT_FALSE(refract_dir({std::sin(above), -std::cos(above), 0.0f}, n, 1.5f, t));
  EXPECT_FLOAT_EQ(fresnel_dielectric(std::cos(above), 1.5f), 1.0f);
}

TEST(Optics, FresnelAtNormalAndGrazingIncidence) {
  EXPECT_NEAR(fresnel_dielectric(1.0f, 1.0f / 1.5f), 0.04f, 1e-5f);  // ((1-1.5)/(1+1.5))^2
  EXPECT_NEAR(fresnel_dielectric(1e-4f, 1.0f / 1.5f), 1.0f, 1e-2f);
  float prev = 0.0f;
  for (int deg = 0; deg < 90; deg += 5) {  // reflectance grows with the angle of incidence
    const float f = fresnel_dielectric(std::cos(glm::radians(float(deg))), 1.0f / 1.5f);
    EXPECT_GE(f, prev - 1e-6f);
    prev = f;
  }
}

TEST(Optics, MirrorReflection) {
  const glm::vec3 r = reflect_dir(glm::normalize(glm::vec3(1.0f, -1.0f, 0.0f)), {0.0f, 1.0f, 0.0f});
  EXPECT_NEAR(r.x, std::sqrt(0.5f), 1e-6f);
  EXPECT_NEAR(r.y, std::sqrt(0.5f), 1e-6f);
}

}  // namespace
}  // namespace hardline
