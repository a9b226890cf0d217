#pragma once
// What the lines need that does not depend on the view, computed once per mesh and kept
// with the resident scene: the feature mesh, its curvature, ridges and valleys. Per frame,
// view_lines() adds contours, suggestive contours and highlights from it.
#include <memory>

#include "features/curvature.h"
#include "features/feature_lines.h"
#include "features/feature_mesh.h"
#include "features/mesh_prep.h"
#include "features/view_lines.h"
#include "scene/scene.h"
#include "scene/scene_data.h"

namespace hardline {

struct FeatureCacheOptions {
  PrepOptions prep;           // feature-mesh size and smoothing
  LineThresholds thresholds;  // the ridge/valley threshold is applied here, once
};

struct FeatureCache {
  FeatureMesh mesh;  // the feature mesh (the scene's meshes merged, possibly prepared)
  CurvatureField curvature;
  FeatureLines ridges_valleys;  // all of them, visible or not
  LineThresholds thresholds;
  size_t source_faces = 0;      // faces of the scene before preparation
  double prep_ms = 0.0;         // merge + weld + Taubin + decimation + Taubin
  double curvature_ms = 0.0;    // curvature and its derivative
  double ridges_ms = 0.0;       // ridges and valleys
  // Volume scenes (features/volume_isosurface.h): the iso-surfaces as a resident scene, what
  // the lines are depth-tested against (a volume has no surface of its own). Null for meshes.
  std::shared_ptr<const Scene> depth_scene;
};

// Throws FeatureError for a scene without triangles.
FeatureCache build_feature_cache(const SceneData& scene, const FeatureCacheOptions& options = {});
FeatureCache build_feature_cache(FeatureMesh mesh, const FeatureCacheOptions& options = {});

// All lines of `types` for a view (ridges and valleys copied from the cache); not yet
// visibility-tested.
void view_lines(const FeatureCache& cache, const glm::vec3& eye, FeatureTypeMask types, ViewScratch& scratch,
                FeatureLines& out);

}  // namespace hardline
