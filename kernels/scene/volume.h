#pragma once
// A resident scalar volume (docs/design.md "Feature lines", paper §7.2): a dense float grid over
// the active region of an OpenVDB FloatGrid, its index -> world affine transform, value
// range, a 256-bin histogram of the active voxels, and a coarse min/max brick grid for
// empty-space skipping. OpenVDB stays in volume.cpp (TOOLCHAIN.md: 12.9 s per TU); the
// renderer and the feature code see only this header.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include "scene/scene_data.h"

namespace hardline {

constexpr int kVolumeHistogramBins = 256;
constexpr int kBrickSize = 8;  // voxels per brick side for the min/max (skipping) grid
constexpr int kStepBlock = 2;  // trilinear cells per side of a step block (finer skipping)

struct VolumeData {
  std::string name;  // the grid's name ("density")
  // Dense samples, x fastest: value(i,j,k) = values[(k*dims.y + j)*dims.x + i] is the value at
  // index-space point origin + (i,j,k) (voxel centres are at integer index coordinates, as in
  // OpenVDB). The outermost layer is padding at the background value, so trilinear samples
  // anywhere inside the index box [origin, origin + dims - 1] need no bounds checks.
  glm::ivec3 origin{0};
  glm::ivec3 dims{0};
  std::vector<float> values;
  float background = 0.0f;
  // world = linear * index + translation; index = inverse * (world - translation).
  glm::mat3 linear{1.0f};
  glm::vec3 translation{0.0f};
  glm::mat3 inverse{1.0f};
  // Value range of the active voxels, and the range the transfer function's [0, 1] maps to:
  // [min(value_min, background), value_max].
  float value_min = 0.0f, value_max = 0.0f;
  float tf_lo = 0.0f, tf_hi = 1.0f;
  size_t active_voxels = 0;
  std::vector<uint64_t> histogram;  // kVolumeHistogramBins bins over [tf_lo, tf_hi], active voxels
  // Bricks of kBrickSize^3 cells; each holds min/max over the samples from its low corner - 1
  // to + kBrickSize + 1: everything a trilinear lookup inside the brick reads, and what the
  // front of a step of at most one voxel ending in it reads (so jumping a clear brick drops
  // no opacity where a steep edge meets its face).
  glm::ivec3 bricks{0};
  std::vector<float> brick_min, brick_max;
  // Blocks of kStepBlock^3 trilinear cells; each holds min/max over the 5^3 samples from its
  // low corner - 1 to + 3: every sample a step of at most one voxel that ends in the block
  // can read, its front included. A style marks the blocks where that range is clear.
  glm::ivec3 step_blocks{0};
  std::vector<float> step_block_min, step_block_max;
  // Opaque handle to the source OpenVDB grid (iso-surfaces read it); built from `values`
  // on demand when absent.
  std::shared_ptr<const void> native;

  size_t index(int i, int j, int k) const { return (size_t(k) * size_t(dims.y) + size_t(j)) * size_t(dims.x) + size_t(i); }
  float at(int i, int j, int k) const { return values[index(i, j, k)]; }
  float normalized(float v) const { return (v - tf_lo) / (tf_hi - tf_lo); }
  // The world-space box of the grid samples (index box through the transform).
  Bounds world_bounds() const;
};

// Fills histogram, value range (from the samples != background, or all when given) and the
// brick grid from values/dims/origin/transform. Loaders and tests call it after filling
// the samples.
void finish_volume(VolumeData& v, bool values_are_active_only = true);

// Refuses (SceneError) samples the renderer cannot take: a value that is not finite or past
// +/-1e30 (the value range and the transfer function's normalisation overflow), a singular
// transform.
void check_volume_samples(const std::string& path, const VolumeData& v);

// Loads a .vdb: the FloatGrid named "density", else the first FloatGrid. Throws SceneError
// (missing/corrupt file, no float grid, empty grid, non-affine transform, too large).
struct VolumeLoadOptions {
  size_t max_voxels = size_t(1) << 28;  // dense samples; a bigger active box is refused (LoadOptions)
};
std::shared_ptr<const VolumeData> load_vdb(const std::string& path, const VolumeLoadOptions& options = {});

// A triangle mesh of the iso-surfaces at `isovalues` (OpenVDB tools::volumeToMesh, quads
// split, faces oriented out of the material), merged, in world space. `adaptivity` in [0, 1]
// merges flat regions (0: none). `downsample` > 1 first box-filters the samples by that
// factor per axis: the surface gets about downsample^2 times fewer faces (the feature mesh
// wants tens of thousands, not millions).
struct IsoSurface {
  std::vector<glm::vec3> positions;
  std::vector<glm::uvec3> triangles;
};
IsoSurface extract_isosurfaces(const VolumeData& volume, const std::vector<float>& isovalues,
                               float adaptivity = 0.0f, int downsample = 1);
inline IsoSurface extract_isosurface(const VolumeData& volume, float isovalue, float adaptivity = 0.0f) {
  return extract_isosurfaces(volume, {isovalue}, adaptivity, 1);
}

}  // namespace hardline
