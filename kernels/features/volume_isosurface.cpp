#include "features/volume_isosurface.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <tbb/parallel_for.h>

#include "common/stopwatch.h"
#include "trace/volume_render.h"

namespace hardline {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

float bin_centre(int b) { return (float(b) + 0.5f) / float(kVolumeHistogramBins); }

// The Embree device of the iso-surface depth scenes (they outlive any caller's device).
const EmbreeDevice& depth_device() {
  static const EmbreeDevice device;
  return device;
}

}  // namespace

std::vector<IsoValueChoice> choose_isovalues(const VolumeData& v, const TransferFunction& tf,
                                             const VolumeFeatureOptions& options) {
  const int n = kVolumeHistogramBins;
  std::vector<double> h(size_t(n), 0.0);
  for (int b = 0; b < n; ++b) {
    double s = 0.0;
    int c = 0;
    for (int k = std::max(0, b - 2); k <= std::min(n - 1, b + 2); ++k, ++c) s += double(v.histogram[size_t(k)]);
    h[size_t(b)] = s / c;
  }
  std::vector<int> peaks;
  for (int b = 0; b < n; ++b) {
    if (!(h[size_t(b)] > 0.0) || !(tf.opacity(bin_centre(b)) > 0.0f)) continue;
    const bool left = b == 0 || h[size_t(b)] > h[size_t(b - 1)];
    const bool right = b == n - 1 || h[size_t(b)] >= h[size_t(b + 1)];
    if (left && right) peaks.push_back(b);
  }
  // A volume whose opaque range holds no local maximum (a ramp into the opaque range):
  // the highest bin where the transfer function is non-zero.
  if (peaks.empty()) {
    int best = -1;
    for (int b = 0; b < n; ++b)
      if (h[size_t(b)] > 0.0 && tf.opacity(bin_centre(b)) > 0.0f && (best < 0 || h[size_t(b)] > h[size_t(best)]))
        best = b;
    if (best >= 0) peaks.push_back(best);
  }
  std::sort(peaks.begin(), peaks.end(), [&](int a, int b) { return h[size_t(a)] > h[size_t(b)]; });
  std::vector<IsoValueChoice> out;
  std::vector<int> taken;
  for (int p : peaks) {
    if (int(out.size()) >= options.max_isovalues) break;
    bool near = false;
    for (int q : taken) near = near || std::abs(p - q) < options.min_peak_separation;
    if (near) continue;
    taken.push_back(p);
    // Down from the peak to the valley below it.
    int valley = p;
    while (valley > 0 && h[size_t(valley - 1)] <= h[size_t(valley)]) --valley;
    float u = 0.5f * (bin_centre(p) + bin_centre(valley));
    // Stay where the transfer function shows something.
    int ub = std::clamp(int(u * float(n)), 0, n - 1);
    while (ub < p && !(tf.opacity(bin_centre(ub)) > 0.0f)) ++ub;
    u = std::max(u, bin_centre(ub) - 0.5f / float(n));
    if (!(tf.opacity(u) > 0.0f)) u = bin_centre(ub);
    IsoValueChoice c;
    c.peak = v.tf_lo + bin_centre(p) * (v.tf_hi - v.tf_lo);
    c.isovalue = v.tf_lo + u * (v.tf_hi - v.tf_lo);
    c.count = uint64_t(h[size_t(p)]);
    out.push_back(c);
  }
  return out;
}

FeatureCache build_scene_feature_cache(const SceneData& scene, const TransferFunction& tf,
                                       const FeatureCacheOptions& options) {
  if (!scene.volume) return build_feature_cache(scene, options);
  VolumeFeatureOptions volume_options;
  volume_options.cache = options;
  return build_volume_feature_cache(*scene.volume, tf, volume_options);
}

FeatureCache build_volume_feature_cache(const VolumeData& v, const TransferFunction& tf,
                                        const VolumeFeatureOptions& options, VolumeFeatureTimings* timings) {
  VolumeFeatureTimings t;
  const auto t_all = std::chrono::steady_clock::now();
  auto t0 = t_all;
  const std::vector<IsoValueChoice> iso = choose_isovalues(v, tf, options);
  t.isovalues_ms = ms_since(t0);
  if (iso.empty()) throw FeatureError("volume: no histogram peak where the transfer function is non-zero");

  t0 = std::chrono::steady_clock::now();
  // Faces grow with the square of the resolution: a cheap pass on a 4x box-filtered grid
  // predicts the full count, and the final pass uses the factor that brings it near the
  // feature mesh's target (decimation of millions of faces would take tens of seconds).
  std::vector<float> values;
  for (const IsoValueChoice& c : iso) values.push_back(c.isovalue);
  const size_t target = options.cache.prep.target_faces;
  int factor = std::max(1, options.downsample);
  if (options.downsample <= 0) {
    factor = 1;
    if (target > 0) {
      const IsoSurface probe = extract_isosurfaces(v, values, options.adaptivity, 4);
      const double full = double(probe.triangles.size()) * 16.0;
      factor = std::clamp(int(std::ceil(std::sqrt(full / double(target)))), 1, 16);
    }
  }
  IsoSurface surf = extract_isosurfaces(v, values, options.adaptivity, factor);
  t.downsample = factor;
  std::vector<glm::vec3> positions = std::move(surf.positions);
  std::vector<glm::uvec3> faces = std::move(surf.triangles);
  t.extract_ms = ms_since(t0);
  t.extracted_faces = faces.size();
  if (faces.empty()) throw FeatureError("volume: the iso-surfaces have no faces");

  t0 = std::chrono::steady_clock::now();
  FeatureMesh mesh = make_feature_mesh(std::move(positions), std::move(faces));
  t.mesh_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  // The coarse level from a coarser extraction, not by decimating this mesh: decimation
  // would take half a second, which a transfer-function change cannot wait for.
  FeatureCacheOptions one_level = options.cache;
  one_level.coarse_faces = 0;
  FeatureCache cache = build_feature_cache(std::move(mesh), one_level);
  if (wants_coarse_level(options.cache, cache.mesh.face_count())) {
    // Faces go with the square of the resolution: the factor that brings the extraction
    // near the coarse level's size, so that it needs no decimation either.
    const double ratio = double(t.extracted_faces) / double(options.cache.coarse_faces);
    const int rough_factor = factor * std::max(2, int(std::ceil(std::sqrt(ratio))));
    IsoSurface rough = extract_isosurfaces(v, values, options.adaptivity, rough_factor);
    if (!rough.triangles.empty()) {
      FeatureCacheOptions rough_options = one_level;
      rough_options.prep.target_faces = 0;  // as extracted
      cache.coarse = std::make_shared<const FeatureCache>(build_feature_cache(
          make_feature_mesh(std::move(rough.positions), std::move(rough.triangles)), rough_options));
    }
  }
  t.cache_ms = ms_since(t0);

  t0 = std::chrono::steady_clock::now();
  SceneData iso_scene;
  iso_scene.source = "iso-surfaces of " + v.name;
  iso_scene.materials.push_back(Material{});
  TriangleMesh tm;
  tm.name = "iso";
  tm.positions = cache.mesh.positions;
  tm.normals = cache.mesh.normals;
  tm.triangles = cache.mesh.faces;
  iso_scene.meshes.push_back(std::move(tm));
  cache.depth_scene = Scene::build(depth_device(), std::move(iso_scene));
  t.depth_scene_ms = ms_since(t0);
  t.total_ms = ms_since(t_all);
  if (timings) *timings = t;
  return cache;
}

DepthBuffer volume_depth_buffer(const Scene& scene, const ShadingSettings& shading, const FeatureCache* cache,
                                const Camera& camera, int width, int height) {
  DepthBuffer buf;
  if (cache && cache->depth_scene) {
    buf = cast_depth_buffer(*cache->depth_scene, camera, width, height);
  } else {
    buf.width = width;
    buf.height = height;
    buf.depth.assign(size_t(width) * size_t(height), kInf);
  }
  if (scene.triangle_count() > 0) {  // meshes beside the volume hide lines too
    const DepthBuffer own = cast_depth_buffer(scene, camera, width, height);
    for (size_t i = 0; i < buf.depth.size(); ++i) buf.depth[i] = std::min(buf.depth[i], own.depth[i]);
  }
  const std::shared_ptr<const VolumeData>& volume = scene.data().volume;
  if (!volume) return buf;
  const VolumeOccupancy& occ = volume_style_of(shading).occupancy(volume);
  if (!occ.any) return buf;
  // Coverage: inside the screen rectangles of the occupied bricks (conservative: a brick's
  // projection lies inside the rectangle of its projected corners), the pixels whose ray
  // meets an occupied brick, so rays through the transparent parts of the box stay
  // background. The rectangles alone covered a third more than the CT head's visible
  // pixels; walking the bricks instead, at equal rays, raised SSIM on all six CT views
  // (+0.0001 to +0.0009) for 0.1 ms of plan at 1/8. Falls back to the box when a brick
  // is behind the eye.
  const VolumeData& v = *volume;
  const ScreenProjection proj(camera, width, height);
  std::vector<uint8_t> covered(size_t(width) * size_t(height), 0);
  bool behind = false;
  for (int bz = 0; bz < v.bricks.z && !behind; ++bz)
    for (int by = 0; by < v.bricks.y && !behind; ++by)
      for (int bx = 0; bx < v.bricks.x && !behind; ++bx) {
        if (!occ.occupied[(size_t(bz) * size_t(v.bricks.y) + size_t(by)) * size_t(v.bricks.x) + size_t(bx)]) continue;
        const glm::vec3 lo = glm::vec3(v.origin) + glm::vec3(glm::ivec3(bx, by, bz) * kBrickSize);
        float x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
        for (int c = 0; c < 8 && !behind; ++c) {
          const glm::vec3 idx = lo + glm::vec3((c & 1) ? kBrickSize : 0, (c & 2) ? kBrickSize : 0, (c & 4) ? kBrickSize : 0);
          glm::vec2 px;
          float depth;
          if (!proj.project(v.linear * idx + v.translation, px, depth)) {
            behind = true;
            break;
          }
          x0 = std::min(x0, px.x); x1 = std::max(x1, px.x);
          y0 = std::min(y0, px.y); y1 = std::max(y1, px.y);
        }
        if (behind) break;
        // Pixel centres (x + 0.5) inside [x0, x1].
        const int ix0 = std::max(0, int(std::ceil(x0 - 0.5f))), ix1 = std::min(width - 1, int(std::floor(x1 - 0.5f)));
        const int iy0 = std::max(0, int(std::ceil(y0 - 0.5f))), iy1 = std::min(height - 1, int(std::floor(y1 - 0.5f)));
        for (int y = iy0; y <= iy1; ++y)
          std::fill(covered.begin() + ptrdiff_t(size_t(y) * size_t(width) + size_t(ix0)),
                    covered.begin() + ptrdiff_t(size_t(y) * size_t(width) + size_t(ix1) + 1), uint8_t(1));
      }
  const PinholeRays rays(camera, width, height);
  tbb::parallel_for(0, height, [&](int y) {
    for (int x = 0; x < width; ++x) {
      const size_t i = size_t(y) * size_t(width) + size_t(x);
      float& d = buf.depth[i];
      if (d != kInf || (!behind && !covered[i])) continue;
      float t0 = 0.0f, t1 = kInf;
      const glm::vec3 dir = rays.direction(float(x) + 0.5f, float(y) + 0.5f);
      if (volume_ray_box(v, occ, rays.origin, dir, t0, t1) && volume_ray_occupied(v, occ, rays.origin, dir))
        d = t1;  // covered, nothing to hide lines behind: the box exit
    }
  });
  return buf;
}

VolumeFeatureUpdater::VolumeFeatureUpdater(std::shared_ptr<const VolumeData> volume, VolumeFeatureOptions options)
    : volume_(std::move(volume)), options_(std::move(options)) {
  worker_ = std::thread([this] { run(); });
}

VolumeFeatureUpdater::~VolumeFeatureUpdater() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  worker_.join();
}

void VolumeFeatureUpdater::set_transfer_function(const TransferFunction& tf) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_ = tf;
  }
  cv_.notify_all();
}

std::shared_ptr<const FeatureCache> VolumeFeatureUpdater::current() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return current_;
}

uint64_t VolumeFeatureUpdater::generation() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return generation_;
}

std::string VolumeFeatureUpdater::last_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return error_;
}

VolumeFeatureTimings VolumeFeatureUpdater::last_timings() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return timings_;
}

bool VolumeFeatureUpdater::wait_idle(double timeout_ms) const {
  std::unique_lock<std::mutex> lock(mutex_);
  return cv_.wait_for(lock, std::chrono::duration<double, std::milli>(timeout_ms),
                      [&] { return !busy_ && !pending_; });
}

void VolumeFeatureUpdater::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    cv_.wait(lock, [&] { return stop_ || pending_.has_value(); });
    if (stop_) return;
    const TransferFunction tf = std::move(*pending_);
    pending_.reset();
    busy_ = true;
    lock.unlock();
    std::shared_ptr<const FeatureCache> built;
    std::string error;
    VolumeFeatureTimings timings;
    try {
      built = std::make_shared<const FeatureCache>(build_volume_feature_cache(*volume_, tf, options_, &timings));
    } catch (const std::exception& e) {
      error = e.what();
    }
    lock.lock();
    if (built) current_ = std::move(built);  // a failed build keeps the previous features
    error_ = error;
    timings_ = timings;
    ++generation_;
    busy_ = false;
    cv_.notify_all();
  }
}

}  // namespace hardline
