#include "trace/camera.h"

#include <cmath>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

namespace hardline {

namespace {
bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
}  // namespace

Camera orbit_camera(const Bounds& bounds, const Orbit& orbit, float vfov_deg) {
  if (!std::isfinite(orbit.azimuth_deg) || !std::isfinite(orbit.elevation_deg) || !std::isfinite(orbit.distance))
    throw CameraError("orbit: azimuth, elevation and distance must be finite numbers");
  if (orbit.distance <= 0.0f) throw CameraError("orbit: distance must be > 0 (a multiple of the scene's bounding radius)");
  if (std::fabs(orbit.elevation_deg) >= 90.0f)
    throw CameraError("orbit: elevation must be strictly between -90 and 90 degrees");
  if (bounds.empty()) throw CameraError("orbit: the scene has empty bounds");
  const float az = glm::radians(orbit.azimuth_deg);
  const float el = glm::radians(orbit.elevation_deg);
  const glm::vec3 dir{std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)};
  Camera camera;
  camera.target = bounds.center();
  camera.eye = camera.target + dir * (orbit.distance * std::max(bounds.radius(), 1e-6f));
  camera.up = {0.0f, 1.0f, 0.0f};
  camera.vfov_deg = vfov_deg;
  validate_camera(camera);
  return camera;
}

void validate_camera(const Camera& camera) {
  if (!finite(camera.eye) || !finite(camera.target) || !finite(camera.up) || !std::isfinite(camera.vfov_deg))
    throw CameraError("camera: eye, target, up and fov must be finite numbers (got NaN or Inf)");
  if (!(camera.vfov_deg > 0.0f && camera.vfov_deg < 180.0f))
    throw CameraError("camera: vertical field of view must be in (0, 180) degrees, got " +
                      std::to_string(camera.vfov_deg));
  const glm::vec3 view = camera.target - camera.eye;
  const float len = glm::length(view);
  if (!(len > 0.0f)) throw CameraError("camera: eye and target are the same point");
  if (!(glm::length(camera.up) > 0.0f)) throw CameraError("camera: up vector is zero");
  const float s = glm::length(glm::cross(view / len, glm::normalize(camera.up)));
  if (s < 1e-6f) throw CameraError("camera: up vector is parallel to the view direction");
}

PinholeRays::PinholeRays(const Camera& camera, int width, int height) {
  validate_camera(camera);
  if (width <= 0 || height <= 0) throw CameraError("camera: frame size must be positive");
  origin = camera.eye;
  forward = glm::normalize(camera.target - camera.eye);
  const glm::vec3 r = glm::normalize(glm::cross(forward, camera.up));
  const glm::vec3 u = glm::cross(r, forward);
  const float half_h = std::tan(glm::radians(camera.vfov_deg) * 0.5f);
  const float half_w = half_h * float(width) / float(height);
  right = r * (2.0f * half_w / float(width));
  down = -u * (2.0f * half_h / float(height));
  corner = forward - r * half_w + u * half_h;
}

}  // namespace hardline
