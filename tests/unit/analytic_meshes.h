#pragma once
// Meshes of shapes whose curvature and lines are known in closed form, built in code for
// the feature-line tests (no files needed); test code, not the engine's.
#include <functional>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "features/feature_mesh.h"
#include "scene/scene_data.h"

namespace hardline {

// Subdivided icosahedron projected to the sphere: near-uniform triangles (20 * 4^levels).
FeatureMesh icosphere(const glm::vec3& center, float radius, int levels);
// Open cylinder around the y axis, y in [-half_height, half_height].
FeatureMesh cylinder(float radius, float half_height, int segments, int rings);
// Closed profile curve (rho(t), y(t)), t in [0, 2 pi), revolved around the y axis; the
// profile must run counter-clockwise in the (rho, y) plane for outward normals.
FeatureMesh revolve_closed_profile(const std::function<glm::vec2(float)>& profile, int profile_segments,
                                   int around_segments);
// Torus around the y axis: major radius R, tube radius a.
FeatureMesh torus(float R, float a, int tube_segments, int around_segments);
// Height field z = f(x, y) on [x0, x1] x [y0, y1], normals towards +z.
FeatureMesh height_field(const std::function<float(float, float)>& f, glm::vec2 lo, glm::vec2 hi, int nx, int ny);

// A one-mesh scene of a feature mesh (for Embree visibility in tests).
SceneData scene_from_feature_mesh(const FeatureMesh& mesh, const std::string& name);

}  // namespace hardline
