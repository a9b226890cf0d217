#include <cmath>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>

#include "trace/camera.h"

namespace hardline {
namespace {

Bounds unit_box() {
  Bounds b;
  b.extend({-1.0f, -1.0f, -1.0f});
  b.extend({1.0f, 1.0f, 1.0f});
  return b;
}

void expect_near(const glm::vec3& a, const glm::vec3& b, float tol = 1e-5f) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

TEST(Camera, OrbitAzimuthZeroLooksDownMinusZ) {
  const Bounds b = unit_box();
  const Camera c = orbit_camera(b, Orbit{0.0f, 0.0f, 2.0f});
  expect_near(c.target, {0.0f, 0.0f, 0.0f});
  expect_near(c.eye, {0.0f, 0.0f, 2.0f * std::sqrt(3.0f)});
}

TEST(Camera, OrbitAzimuthAndElevation) {
  Bounds b;
  b.extend({1.0f, 2.0f, 3.0f});
  b.extend({3.0f, 4.0f, 5.0f});  // centre (2,3,4), radius sqrt(3)
  const Camera c = orbit_camera(b, Orbit{90.0f, 30.0f, 1.0f});
  const float r = std::sqrt(3.0f);
  expect_near(c.eye, glm::vec3(2.0f, 3.0f, 4.0f) + r * glm::vec3(std::cos(glm::radians(30.0f)), 0.5f, 0.0f));
}

TEST(Camera, OrbitRejectsPoleAndNaN) {
  EXPECT_THROW(orbit_camera(unit_box(), Orbit{0.0f, 90.0f, 2.0f}), CameraError);
  EXPECT_THROW(orbit_camera(unit_box(), Orbit{NAN, 0.0f, 2.0f}), CameraError);
  EXPECT_THROW(orbit_camera(unit_box(), Orbit{0.0f, 0.0f, -1.0f}), CameraError);
}

TEST(Camera, ValidateRejectsBadCameras) {
  Camera c;
  c.eye = {NAN, 0.0f, 0.0f};
  EXPECT_THROW(validate_camera(c), CameraError);
  c = Camera{};
  c.target = c.eye;
  EXPECT_THROW(validate_camera(c), CameraError);
  c = Camera{};
  c.up = glm::normalize(c.target - c.eye);
  EXPECT_THROW(validate_camera(c), CameraError);
  c = Camera{};
  c.vfov_deg = 180.0f;
  EXPECT_THROW(validate_camera(c), CameraError);
  c.vfov_deg = std::numeric_limits<float>::infinity();
  EXPECT_THROW(validate_camera(c), CameraError);
}

TEST(Camera, RayDirectionsAtFrameCornersAndCentre) {
  Camera c;
  c.eye = {0.0f, 0.0f, 0.0f};
  c.target = {0.0f, 0.0f, -1.0f};
  c.up = {0.0f, 1.0f, 0.0f};
  c.vfov_deg = 90.0f;
  const int w = 200, h = 100;
  const PinholeRays rays(c, w, h);
  // vfov 90: the top edge is at 45 degrees; aspect 2 puts the side edges at atan(2).
  expect_near(rays.direction(0.0f, 0.0f), {-2.0f, 1.0f, -1.0f});
  expect_near(rays.direction(float(w), 0.0f), {2.0f, 1.0f, -1.0f});
  expect_near(rays.direction(0.0f, float(h)), {-2.0f, -1.0f, -1.0f});
  expect_near(rays.direction(float(w), float(h)), {2.0f, -1.0f, -1.0f});
  expect_near(rays.direction(w * 0.5f, h * 0.5f), {0.0f, 0.0f, -1.0f});
  // The centre of pixel (0,0) is half a pixel in from the corner.
  expect_near(rays.direction(0.5f, 0.5f), {-2.0f + 0.01f, 1.0f - 0.01f, -1.0f});  // a pixel is 0.02 wide
}

}  // namespace
}  // namespace hardline
