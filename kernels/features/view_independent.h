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

// Faces of the coarse level (FeatureCache::coarse) for views planned at 1/8: there a buffer
// cell is 8 pixels, while the lines of a 50k-face mesh are 2-4 pixels a segment, so a quarter
// of the faces puts the same cells on the lines (SSIM within 0.001 at equal rays on the
// shared meshes) at a third of the lines' cost (Buddha: lines, visibility and splats 4.5 ->
// 1.6 ms at 1024x768).
constexpr size_t kDefaultCoarseFeatureFaces = 12'500;

struct FeatureCacheOptions {
  PrepOptions prep;           // feature-mesh size and smoothing
  LineThresholds thresholds;  // the ridge/valley threshold is applied here, once
  // The coarse level's faces (0: none). Built only for a feature mesh of more than twice as
  // many faces, and not with prep.target_faces 0 (the mesh kept as it is, at any size).
  size_t coarse_faces = kDefaultCoarseFeatureFaces;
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
  // The same lines from a feature mesh of about FeatureCacheOptions::coarse_faces faces (this
  // one decimated; for a volume, a coarser extraction), for views planned at
  // kCoarseLinesScale or coarser; null where the mesh is small already.
  std::shared_ptr<const FeatureCache> coarse;
  // Volume scenes (features/volume_isosurface.h): the iso-surfaces as a resident scene, what
  // the lines are depth-tested against (a volume has no surface of its own). Null for meshes.
  std::shared_ptr<const Scene> depth_scene;
};

// Whether a feature mesh of `faces` faces, prepared under `options`, gets a coarse level.
bool wants_coarse_level(const FeatureCacheOptions& options, size_t faces);
// The plan scale from which view_lines_cache() answers with the coarse level.
constexpr int kCoarseLinesScale = 8;
// The cache whose lines a view planned at `plan_scale` draws: the coarse level where there
// is one and the scale is coarse enough, else `cache` itself.
const FeatureCache& view_lines_cache(const FeatureCache& cache, int plan_scale);

// Throws FeatureError for a scene without triangles.
FeatureCache build_feature_cache(const SceneData& scene, const FeatureCacheOptions& options = {});
FeatureCache build_feature_cache(FeatureMesh mesh, const FeatureCacheOptions& options = {});

// All lines of `types` for a view (ridges and valleys copied from the cache); not yet
// visibility-tested.
void view_lines(const FeatureCache& cache, const glm::vec3& eye, FeatureTypeMask types, ViewScratch& scratch,
                FeatureLines& out);

}  // namespace hardline
