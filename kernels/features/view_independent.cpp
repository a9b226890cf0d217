#include "features/view_independent.h"

#include <chrono>

#include "common/stopwatch.h"
#include "features/ridges_valleys.h"

namespace hardline {

namespace {
FeatureCache finish(FeatureCache cache, const FeatureCacheOptions& options) {
  cache.thresholds = options.thresholds;
  auto t0 = std::chrono::steady_clock::now();
  cache.curvature = compute_curvature(cache.mesh);
  cache.curvature_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  extract_ridges_valleys(cache.mesh, cache.curvature, cache.thresholds, true, cache.ridges_valleys);
  extract_ridges_valleys(cache.mesh, cache.curvature, cache.thresholds, false, cache.ridges_valleys);
  cache.ridges_ms = ms_since(t0);
  if (wants_coarse_level(options, cache.mesh.face_count())) {
    // The feature mesh is smoothed already: decimation alone.
    std::vector<glm::vec3> positions = cache.mesh.positions;
    std::vector<glm::uvec3> faces = cache.mesh.faces;
    decimate(positions, faces, options.coarse_faces);
    if (!faces.empty()) {
      FeatureCache coarse;
      coarse.source_faces = cache.mesh.face_count();
      coarse.mesh = make_feature_mesh(std::move(positions), std::move(faces));
      FeatureCacheOptions one_level = options;
      one_level.coarse_faces = 0;
      cache.coarse = std::make_shared<const FeatureCache>(finish(std::move(coarse), one_level));
    }
  }
  return cache;
}
}  // namespace

bool wants_coarse_level(const FeatureCacheOptions& options, size_t faces) {
  // Not with prep.target_faces 0 ("the mesh as it is"): that mesh may have any size, and
  // decimating 871k faces takes seconds.
  return options.coarse_faces > 0 && options.prep.target_faces > 0 && faces > 2 * options.coarse_faces;
}

const FeatureCache& view_lines_cache(const FeatureCache& cache, int plan_scale) {
  return cache.coarse && plan_scale >= kCoarseLinesScale ? *cache.coarse : cache;
}

FeatureCache build_feature_cache(const SceneData& scene, const FeatureCacheOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  FeatureMesh full = feature_mesh_from_scene(scene);
  FeatureCache cache;
  cache.source_faces = full.face_count();
  cache.mesh = options.prep.target_faces > 0 && full.face_count() > options.prep.target_faces
                   ? prepare_feature_mesh(full, options.prep)
                   : std::move(full);
  cache.prep_ms = ms_since(t0);
  return finish(std::move(cache), options);
}

FeatureCache build_feature_cache(FeatureMesh mesh, const FeatureCacheOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  FeatureCache cache;
  cache.source_faces = mesh.face_count();
  cache.mesh = options.prep.target_faces > 0 && mesh.face_count() > options.prep.target_faces
                   ? prepare_feature_mesh(mesh, options.prep)
                   : std::move(mesh);
  cache.prep_ms = ms_since(t0);
  return finish(std::move(cache), options);
}

void view_lines(const FeatureCache& cache, const glm::vec3& eye, FeatureTypeMask types, ViewScratch& scratch,
                FeatureLines& out) {
  extract_view_lines(cache.mesh, cache.curvature, eye, types, cache.thresholds, scratch, out);
  for (const LineSegment& s : cache.ridges_valleys.segments)
    if (types & bit(s.type)) out.add(s);
}

}  // namespace hardline
