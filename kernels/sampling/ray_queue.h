#pragma once
// The ray queue (paper §5): pixels sorted into a fixed number of priority buckets by a
// counting pass (no full sort), in a seeded random order inside each bucket so a bucket cut
// off by the deadline leaves no hole, highest priority first. The order is random per 4x4
// block, not per pixel: a bucket's pixels of one block stay together, so they trace as one
// coherent packet, and a cut-off still spreads over the whole frame. The base lattice
// (level 0 of the pattern) always goes first, in its own bucket: with it every frame
// reconstructs.
#include <cstdint>
#include <vector>

#include "sampling/priority.h"

namespace hardline {

constexpr int kDefaultBuckets = 64;
constexpr int kQueueBlock = 4;  // pixels a side of the blocks shuffled as units

struct RayQueue {
  int width = 0;
  std::vector<uint32_t> pixels;        // y * width + x, in trace order
  std::vector<uint32_t> bucket_begin;  // bucket b is pixels[bucket_begin[b], bucket_begin[b+1])
  int buckets() const { return int(bucket_begin.size()) - 1; }
  // The first bucket whose end is past `done` rays (buckets() when all are done).
  int buckets_done(size_t done) const;
};

struct RayQueueInput {
  int width = 0, height = 0;
  const float* p_feat = nullptr;   // per pixel, in [0, 1]; negative: background, no ray
  const uint8_t* level = nullptr;  // per pixel pattern level (FractalPattern::level)
  PriorityMap map;
  int buckets = kDefaultBuckets;   // priority buckets after the base-lattice bucket
  uint32_t seed = 1;
  // Background pixels in one last bucket instead of no ray at all: a progressive session
  // that exhausts the queue then equals the full render even where the (lower-resolution)
  // feature buffer called an object pixel background.
  bool background_last = false;
};

RayQueue build_ray_queue(const RayQueueInput& in);

// Threshold mode (paper §4.2): the pixels with p_ray > 0, in scan order.
std::vector<uint32_t> threshold_selection(const RayQueueInput& in);

}  // namespace hardline
