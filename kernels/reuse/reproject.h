#pragma once
// Sample reuse across camera motion (reverse reprojection caching, Nehab et al. 2007; the
// render cache, Walter et al. 1999): a new view's frame first shows every sample the last view
// kept that is still valid from the new camera, so its rays go where nothing is known yet.
//
// The store is a list of points (SurfaceSample: world position, normals, view-independent
// radiance), not a per-pixel image: samples that land on one pixel of a new view are not lost
// (at one sample a pixel, each view dropped about half its density in collisions). Each is
// projected into the new view; of those landing on one pixel the nearest wins. A winner is
// dropped when the new camera sees its back, when the new view's feature buffer calls the
// pixel background, when the plan's depth pass (the coverage buffer, at the feature
// buffer's scale) sees a nearer surface all around it, or when a sample landing next to it
// is much nearer: the sample is occluded there. What
// passes becomes a sample of the new frame, its highlight evaluated for the new view, and is
// marked reused (SampleSet::reused), so the first pass of the new view's queue skips it. The
// others landing on its pixel stay in the store when they lie on its surface (within the
// depth tolerance); the rest are dropped. Past the store's capacity the oldest go first.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "features/visibility.h"
#include "reconstruct/sample_set.h"
#include "trace/trace_context.h"

namespace hardline {

struct ReuseOptions {
  // A sample is occluded when it lies farther than every depth in the 3x3 coverage cells
  // around it by more than this share of its depth plus `bias` (< 0: 2e-3 x the scene's
  // bounding radius, the line visibility test's tolerance).
  float depth_tolerance = 0.005f;
  float bias = -1.0f;
  // The coverage cells are coarser than pixels, so near an occluder's edge they cannot tell;
  // there the samples themselves do (the render cache's depth culling): one is dropped when a
  // sample landing next to it (3x3 pixels) is nearer by more than this share of its depth
  // plus `bias`. At a silhouette this drops some valid samples behind it; those are traced.
  float neighbour_gap = 0.03f;
  // Samples older than this many frames are dropped (traced again when their pixel's turn comes).
  int max_age = 1000;
  // The store holds at most this many points per frame pixel (its memory: 32 bytes a point).
  float points_per_pixel = 0.5f;
};

struct ReuseStats {
  size_t kept = 0;        // points in the store before this view
  size_t stored = 0;      // points in it after
  size_t landed = 0;      // of which projected into the new frame, facing its camera
  size_t reused = 0;      // samples the new frame starts with
  size_t occluded = 0;    // winners the depth test dropped (coverage or neighbours)
  size_t background = 0;  // winners on pixels the feature buffer calls background
};

class SampleReuse {
 public:
  // Before a new view's samples are reset: adds the samples the last view traced (not those
  // it reused: they are in the store already) to the store.
  void keep_last_view(const SampleSet& samples);
  // After reset_samples for the new view: fills `samples` (which must keep surfaces) from the
  // kept view. `coverage`: the plan's depth buffer (FramePlan::depth), at `scale` (frame
  // pixels per buffer pixel); empty: no occlusion test. Deterministic at any thread count.
  ReuseStats reproject(const TraceContext& ctx, const DepthBuffer& coverage, int scale, SampleSet& samples,
                       const ReuseOptions& options = {});
  // Forgets every point (scene, look or size changed).
  void clear();
  // What the store holds, in bytes, besides the frame's own samples.
  size_t bytes() const;
  size_t points() const { return points_.size(); }

 private:
  // Whether a point landing in the 3x3 pixels around (x, y) lies nearer than depth `than`.
  bool nearer_neighbour(int x, int y, int w, int h, float than) const;
  // Keeps the youngest `capacity` points, in their order.
  void keep_youngest(size_t capacity);

  std::vector<SurfaceSample> points_;
  std::vector<uint64_t> nearest_;      // per new pixel: depth bits << 32 | point, all ones: none
  std::vector<uint32_t> pixel_;        // per point: its pixel in the new view (kNoPixel: none)
  std::vector<uint8_t> keep_;          // per point: it stays in the store
  std::vector<float> depth_;           // per point: its depth in the new view
  std::vector<uint32_t> tile_;         // per point: its tile there
  std::vector<uint32_t> by_tile_;      // the points landing in the new view, tile by tile
  std::vector<size_t> tile_begin_, tile_next_;
  std::vector<SurfaceSample> sorted_;  // the store being rewritten in tile order
};

// The colour a kept sample shows from a new view: its diffuse part plus the Phong highlight
// for that view (shade_opaque's, from the kept normal, material and light visibility).
struct Highlights {
  struct Lobe {
    float weight = 0.0f, shininess = 0.0f, min_cos = 2.0f;
  };
  std::vector<Lobe> lobes;  // per material
  glm::vec3 light, eye;
  explicit Highlights(const TraceContext& ctx);
  glm::vec3 radiance(const SurfaceSample& s) const;
};

}  // namespace hardline
