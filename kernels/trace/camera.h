#pragma once
// One pinhole camera model everywhere: eye/target/up/vertical fov, or the orbit form
// around the scene's bounding-box centre. Invalid cameras are rejected, never traced.
#include <stdexcept>
#include <string>

#include <glm/vec3.hpp>

#include "scene/scene_data.h"

namespace hardline {

class CameraError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct Camera {
  glm::vec3 eye{0.0f, 0.0f, 5.0f};
  glm::vec3 target{0.0f, 0.0f, 0.0f};
  glm::vec3 up{0.0f, 1.0f, 0.0f};
  float vfov_deg = 40.0f;
};

// Azimuth around +Y from +Z towards +X, elevation above the XZ plane, distance in
// multiples of the scene's bounding radius.
struct Orbit {
  float azimuth_deg = 30.0f;
  float elevation_deg = 20.0f;
  float distance = 2.5f;
};

Camera orbit_camera(const Bounds& bounds, const Orbit& orbit, float vfov_deg = 40.0f);

// Throws CameraError for non-finite values, eye == target, up parallel to the view
// direction, or a field of view outside (0, 180).
void validate_camera(const Camera& camera);

// The per-frame ray generator: the direction through the centre of pixel (x, y) of a
// width x height frame, pixel (0, 0) at the top left. Precomputed once per frame.
struct PinholeRays {
  glm::vec3 origin;
  glm::vec3 forward;  // through the frame centre, unit
  glm::vec3 right;    // per pixel step along x (scaled)
  glm::vec3 down;     // per pixel step along y (scaled)
  glm::vec3 corner;   // direction to the top-left corner of the frame (pixel edge, not centre)

  PinholeRays(const Camera& camera, int width, int height);
  // Unnormalised direction through the point (x, y) in pixel units; (0.5, 0.5) is the centre
  // of pixel (0, 0). Embree does not need unit directions.
  glm::vec3 direction(float x, float y) const { return corner + right * x + down * y; }
};

}  // namespace hardline
