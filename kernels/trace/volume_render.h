#pragma once
// Direct volume rendering (paper §7.2): rays are marched through the volume's box in index
// space (the affine index->world map keeps the ray parameter t), with trilinear samples of
// the dense grid, the transfer function pre-integrated over each step, Phong shading
// from the central-difference gradient and the scene's light, front-to-back compositing
// and early termination. Empty-space skipping uses the volume's 8^3 min/max bricks: a brick
// whose value range maps to zero opacity under the transfer function is jumped over, landing
// on the same sample positions plain marching would use; the bricks are walked with a 3D
// DDA, and inside an occupied brick a step that ends in a clear 2^3-cell block is not
// sampled at all (VolumeOccupancy::clear_blocks). Both ranges include what a step's front
// reads, so for steps of up to a voxel skipping gives the image plain marching gives.
//
// The box is not an Embree geometry: the tracer intersects it analytically per ray, and
// composites the segment in front of the first surface hit (or to the box exit on a miss)
// over the surface or background colour. Meshes and a volume can share a scene.
#include <algorithm>
#include <atomic>
#include <memory>
#include <mutex>
#include <vector>

#include <embree3/rtcore.h>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "scene/volume.h"
#include "trace/transfer_function.h"

namespace hardline {

struct TraceContext;
struct ShadingSettings;

class VolumeStyle;

// Which bricks can contribute under one style, the index-space box of those bricks (local
// coordinates, 0 = VolumeData::origin), and the trilinear cells inside them that no step
// can see.
struct VolumeOccupancy {
  std::vector<uint8_t> occupied;  // per brick, VolumeData brick order
  bool any = false;
  glm::vec3 box_lo{0.0f}, box_hi{0.0f};  // local index space, tight around occupied bricks
  // One bit per step block (VolumeData::step_blocks): set when the block's value range is
  // clear under the style, so any step ending in the block is transparent wherever its
  // front lies. Empty when the style's step can be longer than a voxel along an index axis.
  std::vector<uint64_t> clear_blocks;
  bool block_clear(size_t block) const { return (clear_blocks[block >> 6] >> (block & 63)) & 1u; }
};
VolumeOccupancy compute_occupancy(const VolumeData& volume, const VolumeStyle& style);

struct VolumeStyleOptions {
  float step = 1.0f;                // sample spacing, in the volume's smallest voxel spacing
  bool skip_empty = true;           // empty-space skipping on the brick grid
  float termination = 0.99f;        // stop once accumulated opacity reaches this
  float specular = 0.25f;           // Phong weight of the gradient shading
  float shininess = 32.0f;
};

// A transfer function with the marching parameters: what ShadingSettings::volume points to.
// Immutable apart from the per-volume occupancy it caches (thread-safe).
class VolumeStyle {
 public:
  explicit VolumeStyle(TransferFunction tf, const VolumeStyleOptions& options = {});
  const TransferFunction& tf() const { return tf_; }
  const VolumeStyleOptions& options() const { return options_; }
  // Pre-integrated classification (Engel, Kraus and Ertl 2001): the premultiplied colour and
  // opacity of one step of options().step reference lengths over which the value runs
  // linearly from u_front to u_back (both normalised), integrated through the transfer
  // function, bilinear in a kPreintegrated^2 table. Point sampling (the value at one end,
  // for the whole step) shows the sample grid as wood-grain rings wherever the transfer
  // function is steep (bone); the integral follows the surface between samples.
  static constexpr int kPreintegrated = 128;
  glm::vec4 segment(float u_front, float u_back) const {
    constexpr float top = float(kPreintegrated - 1);
    float x = u_front * top, y = u_back * top;
    x = x < 0.0f ? 0.0f : (x > top ? top : x);
    y = y < 0.0f ? 0.0f : (y > top ? top : y);
    const int i = std::min(int(x), kPreintegrated - 2), j = std::min(int(y), kPreintegrated - 2);
    const float fx = x - float(i), fy = y - float(j);
    const glm::vec4* row = &preintegrated_[size_t(i) * kPreintegrated + size_t(j)];
    const glm::vec4 a = row[0] + (row[1] - row[0]) * fy;
    const glm::vec4 b = row[kPreintegrated] + (row[kPreintegrated + 1] - row[kPreintegrated]) * fy;
    return a + (b - a) * fx;
  }
  // True when segment() is exactly 0 for these ends: no bin the step (or its bilinear
  // neighbours) crosses has any opacity. One small table, read before the big one, since
  // most steps through a CT scan cross clear tissue.
  bool clear_segment(float u_front, float u_back) const {
    constexpr float top = float(kPreintegrated - 1);
    const float lo = std::min(u_front, u_back) * top, hi = std::max(u_front, u_back) * top;
    const int i = lo <= 0.0f ? 0 : (lo >= top ? kPreintegrated - 1 : int(lo));
    const int j = hi <= 0.0f ? 0 : (hi >= top ? kPreintegrated - 1 : int(hi) + 1);
    return next_opaque_bin_[size_t(i)] > j;
  }
  // Where in that step its opacity sits (0: the front, 1: the back), opacity-weighted: the
  // point to shade at, so the normal is the surface's where the step enters it.
  float segment_centre(float u_front, float u_back) const {
    constexpr float top = float(kPreintegrated - 1);
    const int i = std::clamp(int(u_front * top + 0.5f), 0, kPreintegrated - 1);
    const int j = std::clamp(int(u_back * top + 0.5f), 0, kPreintegrated - 1);
    return centre_[size_t(i) * kPreintegrated + size_t(j)];
  }
  const VolumeOccupancy& occupancy(const std::shared_ptr<const VolumeData>& volume) const;
  // clear_segment's table (kPreintegrated + 1 entries), for the vectorised scan.
  const int* next_opaque_bins() const { return next_opaque_bin_.data(); }

 private:
  TransferFunction tf_;
  VolumeStyleOptions options_;
  std::vector<glm::vec4> preintegrated_;  // [front * kPreintegrated + back]
  std::vector<float> centre_;              // the same cells: segment_centre
  std::vector<int> next_opaque_bin_;       // per bin: the first bin at or above with opacity
  // The occupancy for the volume last asked about; entries are never freed while the
  // style lives (readers may hold any of them), and pin their volume so its address cannot
  // be reused.
  struct CacheEntry {
    std::shared_ptr<const VolumeData> volume;
    VolumeOccupancy occupancy;
  };
  mutable std::mutex mutex_;
  mutable std::atomic<const CacheEntry*> cached_{nullptr};
  mutable std::vector<std::unique_ptr<const CacheEntry>> entries_;
};

// The style a volume scene gets when the settings name none: ct-bone, step 1.
const std::shared_ptr<const VolumeStyle>& default_volume_style();
const VolumeStyle& volume_style_of(const ShadingSettings& shading);

// Premultiplied colour and opacity of one ray segment [t_near, t_far] (world ray; t as in
// origin + t * dir, dir need not be unit). `samples` counts the samples taken, if given.
// `occ` is style.occupancy(volume); `skip_empty` false forces plain marching.
glm::vec4 march_volume(const VolumeData& volume, const VolumeStyle& style, const VolumeOccupancy& occ,
                       const glm::vec3& origin, const glm::vec3& dir, float t_near, float t_far,
                       const glm::vec3& light, const ShadingSettings& shading, uint64_t* samples = nullptr);

// The trilinear value at a local index-space point (0 = VolumeData::origin; clamped into the
// sample box), and its central differences one voxel apart along each index axis: the
// march's samples and its shading gradient (before the index -> world map).
float sample_volume(const VolumeData& volume, const glm::vec3& p);
glm::vec3 volume_gradient(const VolumeData& volume, const glm::vec3& p);

// The tracer's hook (shade_packet.cpp): after the primary packet `rh` is intersected, the
// premultiplied volume colour and opacity of each valid lane, up to its surface hit (or the
// box exit on a miss); the lane's colour c becomes vol.rgb + (1 - vol.a) c. Returns false
// (and leaves vol alone) for scenes without a volume.
bool volume_lanes(const TraceContext& ctx, const int* valid, const RTCRayHit16& rh, glm::vec4* vol);

// Ray/box test of a world ray against the box around the volume's occupied bricks; t range
// of the overlap, false on a miss.
bool volume_ray_box(const VolumeData& volume, const VolumeOccupancy& occ, const glm::vec3& origin,
                    const glm::vec3& dir, float& t0, float& t1);
// Whether a world ray can meet any opacity: whether it passes through an occupied brick and,
// where the style has clear blocks, through a block in it that is not clear. What the
// feature buffer counts as covered, so that rays through the empty corners of the box
// between a CT head's bricks, and past its silhouette within a brick, stay background.
bool volume_ray_occupied(const VolumeData& volume, const VolumeOccupancy& occ, const glm::vec3& origin,
                         const glm::vec3& dir);

}  // namespace hardline
