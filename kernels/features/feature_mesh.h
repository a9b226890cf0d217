#pragma once
// The plain mesh the feature lines are computed on: welded positions, Max-weighted vertex
// normals, Voronoi point/corner areas and vertex->face adjacency, as trimesh2 keeps them
// (TriMesh_normals.cc, TriMesh_pointareas.cc). Built from a SceneData (all meshes merged)
// or from raw arrays (tests, the feature-mesh preparation).
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

#include "scene/scene_data.h"

namespace hardline {

struct FeatureMesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::uvec3> faces;
  std::vector<glm::vec3> normals;       // per vertex, unit (Max 1999 weights)
  std::vector<glm::vec3> corner_areas;  // per face: the Voronoi area of each corner
  std::vector<float> point_areas;       // per vertex: sum of its corner areas
  // Vertex -> incident faces, CSR: faces of vertex v are vf_face[vf_begin[v] .. vf_begin[v+1]),
  // and vf_corner says which corner (0..2) of that face v is.
  std::vector<uint32_t> vf_begin;
  std::vector<uint32_t> vf_face;
  std::vector<uint8_t> vf_corner;
  glm::vec3 center{0.0f};  // bounding-sphere approximation (bbox centre, max distance)
  float radius = 0.0f;

  size_t vertex_count() const { return positions.size(); }
  size_t face_count() const { return faces.size(); }
};

// Builds the derived data (normals, areas, adjacency, bounds) from positions and faces.
// Drops degenerate faces (repeated index); throws FeatureError for an empty mesh or an
// index out of range.
FeatureMesh make_feature_mesh(std::vector<glm::vec3> positions, std::vector<glm::uvec3> faces);

// Merges every mesh of the scene into one and welds vertices at identical positions (the
// loaders split vertices along UV and normal seams, which would cut the curvature there).
FeatureMesh feature_mesh_from_scene(const SceneData& scene);

// Welds exactly coincident positions; returns the new index of every old vertex.
std::vector<uint32_t> weld_positions(std::vector<glm::vec3>& positions, std::vector<glm::uvec3>& faces);

}  // namespace hardline
