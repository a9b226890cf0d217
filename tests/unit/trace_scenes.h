#pragma once
// Analytic test scenes built in code, so tracer tests need no files.
#include "scene/scene_data.h"

namespace hardline::test {

// A UV sphere with analytic normals; `segments` around, segments/2 from pole to pole.
TriangleMesh uv_sphere(const glm::vec3& center, float radius, int segments, int material);
// An axis-aligned quad in the plane z = z0 facing +z, spanning [-half, half]^2.
TriangleMesh quad_z(float z0, float half, int material);
SceneData single_sphere_scene(float radius, int segments);

}  // namespace hardline::test
