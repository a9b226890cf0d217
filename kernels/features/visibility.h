#pragma once
// Which parts of the lines the camera sees: each segment is sampled every few pixels on
// screen and each sample is depth-tested against the base mesh (the resident Scene, not
// the feature mesh), then split into visible pieces. Contour pieces with background on
// one side of them on screen are the silhouettes (paper Fig. 2b).
//
// Two depth sources share the test: a DepthBuffer cast with Embree (4x4 packets of
// primary rays; the feature buffer of the next issue uses it too), or rays cast only at
// the samples (a few thousand a frame instead of a whole frame of rays).
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "features/feature_lines.h"
#include "scene/scene.h"
#include "trace/camera.h"

namespace hardline {

// Pixel position and depth (distance along the view axis) of world points for one camera.
struct ScreenProjection {
  PinholeRays rays;
  int width, height;
  glm::vec3 right_n, down_n;  // right / |right|^2, down / |down|^2
  ScreenProjection(const Camera& camera, int width, int height);
  ScreenProjection(const PinholeRays& rays, int width, int height);
  // Returns false for points behind the eye; px in pixel units ((0.5, 0.5) = centre of pixel 0).
  bool project(const glm::vec3& p, glm::vec2& px, float& depth) const;
};

// Depth (along the view axis, +inf where the ray misses) at every pixel centre.
struct DepthBuffer {
  int width = 0, height = 0;
  std::vector<float> depth;
  float at(int x, int y) const { return depth[size_t(y) * size_t(width) + size_t(x)]; }
  bool background(int x, int y) const;  // outside the frame counts as background
};

// Casts the depth buffer with 16-wide packets (trace/ray_packet.h) over 4x4 blocks, 16x16 tiles in parallel.
DepthBuffer cast_depth_buffer(const Scene& scene, const Camera& camera, int width, int height);
// The same coverage with occlusion rays, which stop at the first hit: what a plan without
// lines needs (hits get depth 0, not their distance). At 1/8 of 1024x768, warm, 240 views:
// 19 % less than the depth pass on the Buddha, 13-15 % on the dragons, 5 % on the bunny.
DepthBuffer cast_coverage_buffer(const Scene& scene, const Camera& camera, int width, int height);

struct VisibilityOptions {
  float sample_spacing_px = 2.0f;  // screen distance between depth tests along a segment
  // Each sample is also tested this far to both sides of the line on screen: the sample is
  // visible if any of the three sees at least its depth (contours lie on grazing surface,
  // where one depth sample right at the line is unreliable), and a contour sample with
  // background on one side is a silhouette.
  float side_offset_px = 1.5f;
  float depth_eps = 2e-3f;  // relative depth tolerance
  float bias = -1.0f;       // absolute depth tolerance in world units; < 0: 2e-3 x scene radius
};

// Clips and splits `lines` into their visible pieces (3D, strengths interpolated), keeping
// the types in `types`; contour pieces next to background also go out as Silhouette.
FeatureLines visible_lines(const Scene& scene, const Camera& camera, int width, int height, const FeatureLines& lines,
                           FeatureTypeMask types, const VisibilityOptions& options = {});
// The same test against a depth buffer cast for `camera` at the buffer's size.
FeatureLines visible_lines(const DepthBuffer& depth, const Camera& camera, const FeatureLines& lines,
                           FeatureTypeMask types, float scene_radius, const VisibilityOptions& options = {});

}  // namespace hardline
