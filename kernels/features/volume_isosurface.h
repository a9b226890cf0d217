#pragma once
// The feature mesh of a volume (paper §7.2): iso-values at the highest histogram peaks where
// the transfer function is non-zero, one iso-surface each (OpenVDB volumeToMesh, via
// scene/volume.h), merged, then the feature-mesh preparation (Taubin, decimation, Taubin)
// and the view-independent lines. Rebuilt only when the transfer function changes.
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "features/view_independent.h"
#include "features/visibility.h"
#include "scene/volume.h"
#include "trace/shading.h"
#include "trace/transfer_function.h"

namespace hardline {

struct VolumeFeatureOptions {
  int max_isovalues = 2;         // highest peaks first
  int min_peak_separation = 12;  // histogram bins between two chosen peaks
  float adaptivity = 0.0f;       // volumeToMesh adaptivity (0: uniform triangles)
  // Box-filter factor before extraction; 0 picks it so the surface lands near the cache's
  // prep.target_faces (1: full resolution, then decimation).
  int downsample = 0;
  FeatureCacheOptions cache;     // preparation size/smoothing and line thresholds
};

struct IsoValueChoice {
  float peak = 0.0f;      // the histogram peak (raw value)
  float isovalue = 0.0f;  // where the surface is extracted (raw value)
  uint64_t count = 0;     // smoothed histogram height at the peak
};

// Local maxima of the (5-bin smoothed) histogram with TF opacity > 0 at the peak, highest
// first. The iso-value is taken halfway from the peak down to the valley below it (clamped
// to where the opacity is non-zero): the peak value itself lies inside the material, where
// the noise of a CT scan would make a cloud of small surfaces.
std::vector<IsoValueChoice> choose_isovalues(const VolumeData& volume, const TransferFunction& tf,
                                             const VolumeFeatureOptions& options = {});

struct VolumeFeatureTimings {
  double isovalues_ms = 0, extract_ms = 0, mesh_ms = 0, cache_ms = 0, depth_scene_ms = 0, total_ms = 0;
  size_t extracted_faces = 0;
  int downsample = 1;
};

// The whole chain; the cache's depth_scene holds the prepared mesh for hidden-line tests.
// Throws FeatureError when no iso-surface has any face (e.g. an empty volume).
FeatureCache build_volume_feature_cache(const VolumeData& volume, const TransferFunction& tf,
                                        const VolumeFeatureOptions& options = {},
                                        VolumeFeatureTimings* timings = nullptr);

// A scene's view-independent lines: from its meshes, or for a volume scene from the
// iso-surfaces `tf` shows (ignored for meshes). What every caller (CLI, bench, server) builds.
FeatureCache build_scene_feature_cache(const SceneData& scene, const TransferFunction& tf,
                                       const FeatureCacheOptions& options = {});

// The depth/coverage buffer of a volume scene for the feature buffer: a pixel is object
// where its ray meets the occupied part of the volume box (or any surface); its depth is
// that of the cache's iso-surfaces (or the scene's meshes) where they are hit, else the
// box exit. Pixels outside get +inf (background, no ray).
DepthBuffer volume_depth_buffer(const Scene& scene, const ShadingSettings& shading, const FeatureCache* cache,
                                const Camera& camera, int width, int height);

// Keeps a volume's feature cache current for its transfer function, off the frame path:
// set_transfer_function() returns at once and a background thread rebuilds; current() keeps
// handing out the previous cache until the new one is complete, so frames never wait.
// Changes that arrive during a rebuild are coalesced (only the latest is built).
class VolumeFeatureUpdater {
 public:
  explicit VolumeFeatureUpdater(std::shared_ptr<const VolumeData> volume, VolumeFeatureOptions options = {});
  ~VolumeFeatureUpdater();
  VolumeFeatureUpdater(const VolumeFeatureUpdater&) = delete;
  VolumeFeatureUpdater& operator=(const VolumeFeatureUpdater&) = delete;

  void set_transfer_function(const TransferFunction& tf);
  // The latest complete cache (null before the first build finishes).
  std::shared_ptr<const FeatureCache> current() const;
  uint64_t generation() const;  // completed builds, failed ones included
  std::string last_error() const;  // of the latest build, "" when it succeeded
  VolumeFeatureTimings last_timings() const;
  // Blocks until no build is pending or running, or the timeout passes; true when idle.
  bool wait_idle(double timeout_ms) const;

 private:
  void run();
  std::shared_ptr<const VolumeData> volume_;
  VolumeFeatureOptions options_;
  mutable std::mutex mutex_;
  mutable std::condition_variable cv_;
  std::optional<TransferFunction> pending_;
  bool busy_ = false, stop_ = false;
  std::shared_ptr<const FeatureCache> current_;
  uint64_t generation_ = 0;
  std::string error_;
  VolumeFeatureTimings timings_;
  std::thread worker_;
};

}  // namespace hardline
