#pragma once
// The ray queue (paper §5): pixels sorted into a fixed number of priority buckets by a
// counting pass (no full sort), in a seeded random order inside each bucket so a bucket cut
// off by the deadline leaves no hole, highest priority first. The order is random per 4x4
// block (8x8 on a 1/8 feature buffer), not per pixel: a bucket's pixels of one block stay
// together, so they trace as one coherent packet, and a cut-off still spreads over the
// frame. Optionally blocks go in groups (a square of `group_px` pixels a side, shuffled as
// one unit): a volume ray reads a long run of voxels, and its neighbours' runs are in the
// cache only if they trace soon after it. A cut-off then spreads over the frame by groups.
// The base lattice (level 0 of the pattern) always goes first, in its own bucket: with it
// every frame reconstructs. Inside that bucket its points go coarse to fine, in the
// pattern's own order one period up (the 64-pixel lattice, its square centres, ... the
// 16-pixel lattice, its centres, the rest), each step in the seeded order: a frame that
// traces only part of the lattice has an even part, with no clumps and holes for
// reconstruction to bridge.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "sampling/fractal_pattern.h"
#include "sampling/priority.h"

namespace hardline {

constexpr int kDefaultBuckets = 64;
constexpr int kQueueBlock = 4;        // pixels a side of the blocks shuffled as units ...
constexpr int kQueueBlockCoarse = 8;  // ... on a p_feat grid whose cells are 8k pixels a side
// Blocks shuffled in groups this many pixels a side on volume scenes (AdaptiveSettings):
// CT head at 30 fps, 1024x768, 60-frame streams, 9 interleaved runs in a slow phase of
// this 2-core VM: traced share 0.0101 -> 0.0147, SSIM 0.9487 -> 0.9571 (better in 9 of 9;
// 128 px scored the same; engine and bonsai +0.0008 and +0.0014, head at 10 fps +0.0023).
// Meshes gain nothing: their rays cost about the same scattered.
constexpr int kVolumeQueueGroup = 64;

struct RayQueue {
  int width = 0;
  std::vector<uint32_t> pixels;        // y * width + x, in trace order; [0, filled) written
  size_t filled = 0;                   // = pixels.size() unless built with eager_rays
  std::vector<uint32_t> bucket_begin;  // bucket b is pixels[bucket_begin[b], bucket_begin[b+1])
  int buckets() const { return int(bucket_begin.size()) - 1; }
  // The first bucket whose end is past `done` rays (buckets() when all are done).
  int buckets_done(size_t done) const;
};

struct RayQueueInput {
  int width = 0, height = 0;
  // p_feat in [0, 1], negative: background, no ray. Per pixel, or, with p_feat_scale > 1,
  // per cell of a feature buffer that many pixels a side (p_feat_width x p_feat_height,
  // looked up nearest, as FeatureBuffer::at_frame): the queue then reads the buffer itself
  // rather than a frame-sized copy of it.
  const float* p_feat = nullptr;
  int p_feat_scale = 1;
  int p_feat_width = 0, p_feat_height = 0;  // 0: the frame's size over the scale, rounded up
  // Per pixel pattern level (FractalPattern::level); null: the paper's pattern itself, which
  // lets a buffer whose cells cover whole 4x4 blocks be bucketed a block at a time.
  const uint8_t* level = nullptr;
  PriorityMap map;
  int buckets = kDefaultBuckets;   // priority buckets after the base-lattice bucket
  uint32_t seed = 1;
  // Blocks are shuffled in square groups this many pixels a side (rounded down to whole
  // blocks); at most one block: each block on its own.
  int group_px = 0;
  // The base lattice coarse to fine (above), in this many steps: the last ones of the
  // coarser pattern's levels, the coarser ones merged into the first step; 1: the whole
  // lattice in the seeded order. Grouped blocks take it in one step, so that their groups
  // stay whole runs (a volume traces its whole lattice at the rates it is served at).
  int base_steps = kPatternLevels;
  // Background pixels in one last bucket instead of no ray at all: a progressive session
  // that exhausts the queue then equals the full render even where the (lower-resolution)
  // feature buffer called an object pixel background.
  bool background_last = false;
  // Write only the buckets that hold the first `eager_rays` positions (the base lattice's at
  // least); complete_ray_queue writes the rest when a frame gets there. A frame at 45-60 fps
  // traces 1-3 % of its queue: writing all of it was a third of the queue's time.
  size_t eager_rays = SIZE_MAX;
};

// What one frame size, seed and grouping share from frame to frame: the shuffled block
// order, and the per-pixel bucket store. A session keeps one so a new view pays for neither
// again.
struct RayQueueScratch {
  int blocks_x = 0, blocks_y = 0;
  uint32_t seed = 0;
  int group = 0;                      // blocks a side of a shuffled group
  std::vector<uint32_t> block_order;  // blocks in fill order
  std::vector<uint8_t> part;          // per block: which of the fill's parts holds it
  std::vector<uint16_t> bucket;       // per pixel, block-major (where codes are stored)
  FractalPattern pattern;             // the pattern's levels, where a pixel-wise pass needs them
};

// `scratch` may be null (one is made for the call). The result does not depend on it.
RayQueue build_ray_queue(const RayQueueInput& in, RayQueueScratch* scratch = nullptr);

// Writes the part of a queue that `eager_rays` left out, pixels[filled, queue size), the
// same entries as a queue built whole from `in`, which it builds again (a frame that gets
// this far has time to spare). `pixels` may run on past the queue (rays queued again).
void complete_ray_queue(const RayQueueInput& in, RayQueueScratch* scratch, std::vector<uint32_t>& pixels,
                        size_t& filled);

// Threshold mode (paper §4.2): the pixels with p_ray > 0, in scan order.
std::vector<uint32_t> threshold_selection(const RayQueueInput& in);

}  // namespace hardline
