#include "sampling/ray_queue.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "sampling/fractal_pattern.h"

namespace hardline {

namespace {

// Small fast PRNG (PCG32, O'Neill) for the in-bucket shuffle: reproducible from the seed.
struct Pcg32 {
  uint64_t state;
  explicit Pcg32(uint64_t seed) : state(seed * 6364136223846793005ull + 1442695040888963407ull) {}
  uint32_t next() {
    const uint64_t old = state;
    state = old * 6364136223846793005ull + 1442695040888963407ull;
    const uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
    const uint32_t rot = uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
  }
  uint32_t below(uint32_t n) { return uint32_t((uint64_t(next()) * n) >> 32); }  // Lemire, bias < 2^-32 n
};

void check(const RayQueueInput& in) {
  if (in.width <= 0 || in.height <= 0 || !in.p_feat || !in.level)
    throw std::invalid_argument("ray queue: needs a frame size, p_feat and pattern levels");
  if (in.buckets < 1 || in.buckets > 4096)
    throw std::invalid_argument("ray queue: buckets must be in [1, 4096], got " + std::to_string(in.buckets));
  if (in.p_feat_scale < 1 || in.p_feat_width < 0 || in.p_feat_height < 0)
    throw std::invalid_argument("ray queue: the p_feat grid needs a scale >= 1 and a non-negative size");
}

}  // namespace

int RayQueue::buckets_done(size_t done) const {
  int b = 0;
  while (b < buckets() && bucket_begin[size_t(b) + 1] <= done) ++b;
  return b;
}

namespace {

// The fill walks the block order in this many parts side by side. Fixed, so the counts the
// bucketing pass keeps per part do not depend on the machine; the queue does not either.
constexpr int kFillParts = 8;

// Seeded shuffle of the blocks, and each block's part of it: made once per size and seed.
void prepare_block_order(RayQueueScratch& s, int blocks_x, int blocks_y, uint32_t seed) {
  if (s.blocks_x == blocks_x && s.blocks_y == blocks_y && s.seed == seed && !s.block_order.empty()) return;
  const size_t n = size_t(blocks_x) * size_t(blocks_y);
  s.block_order.resize(n);
  for (uint32_t k = 0; k < n; ++k) s.block_order[k] = k;
  Pcg32 rng(uint64_t(seed) * 1000003ull + 7ull);
  for (uint32_t k = uint32_t(n); k > 1; --k) std::swap(s.block_order[k - 1], s.block_order[rng.below(k)]);
  s.part.resize(n);
  for (int p = 0; p < kFillParts; ++p)
    for (size_t i = n * size_t(p) / kFillParts; i < n * size_t(p + 1) / kFillParts; ++i)
      s.part[s.block_order[i]] = uint8_t(p);
  s.blocks_x = blocks_x;
  s.blocks_y = blocks_y;
  s.seed = seed;
}

// A pixel's bucket from its p_feat and pattern level, for a row at a time. Plain values
// and a loop without branches, so that the compiler vectorises it.
struct BucketCoder {
  PriorityMap map;
  float hi, scale;  // the map's top, and buckets per unit of priority
  int buckets;
  int background;   // the code of a background pixel
  void codes(const float* __restrict p_feat, const uint8_t* __restrict level, uint16_t* __restrict out, int n) const {
    const float a00 = map.a00, a10 = map.a10, a01 = map.a01, a11 = map.a11, a20 = map.a20, a02 = map.a02;
    const float top = hi, per_unit = scale;
    const int last = buckets - 1, background_code = background;
    for (int x = 0; x < n; ++x) {
      const float f = p_feat[x];
      const int l = level[x];
      const float pp = 1.0f - float(l) / float(kPatternLevels - 1);  // pattern_priority(l)
      const float p = a00 + a10 * f + a01 * pp + a11 * f * pp + a20 * f * f + a02 * pp * pp;  // PriorityMap
      // Highest priority first: bucket 1 holds the top of the range.
      int q = int((top - p) * per_unit);
      q = std::min(std::max(q, 0), last);  // not std::clamp: its references keep the loop scalar
      int b = l == 0 ? 0 : 1 + q;
      b = f < 0.0f ? background_code : b;
      out[x] = uint16_t(b);
    }
  }
};

// The p_feat lookup of one frame row: the buffer row and, per frame column, its cell.
struct PFeatGrid {
  const float* values;
  int width, height, scale;
  std::vector<int> column;
  explicit PFeatGrid(const RayQueueInput& in)
      : values(in.p_feat), scale(in.p_feat_scale) {
    width = in.p_feat_width > 0 ? in.p_feat_width : (in.width + scale - 1) / scale;
    height = in.p_feat_height > 0 ? in.p_feat_height : (in.height + scale - 1) / scale;
    column.resize(size_t(in.width));
    for (int x = 0; x < in.width; ++x) column[size_t(x)] = std::min(x / scale, width - 1);
  }
  const float* row(int y) const { return values + size_t(std::min(y / scale, height - 1)) * size_t(width); }
};

}  // namespace

RayQueue build_ray_queue(const RayQueueInput& in, RayQueueScratch* given) {
  check(in);
  RayQueueScratch own;
  RayQueueScratch& scratch = given ? *given : own;
  // Bucket 0: the base lattice; then the priority buckets; then, optionally, background.
  const int total_buckets = in.buckets + 1 + (in.background_last ? 1 : 0);
  const uint16_t none = uint16_t(total_buckets);  // background without a bucket, or outside the frame
  float lo, hi;
  in.map.range(lo, hi);
  const float scale = hi > lo ? float(in.buckets) / (hi - lo) : 0.0f;
  const uint16_t background = in.background_last ? uint16_t(total_buckets - 1) : none;
  const int blocks_x = (in.width + kQueueBlock - 1) / kQueueBlock;
  const int blocks_y = (in.height + kQueueBlock - 1) / kQueueBlock;
  constexpr int kBlockPixels = kQueueBlock * kQueueBlock;
  prepare_block_order(scratch, blocks_x, blocks_y, in.seed);
  const PFeatGrid grid(in);
  // Each pixel's bucket, stored block-major (the 16 pixels of a 4x4 block side by side), so
  // the fill below, which visits blocks in random order, reads one cache line per block
  // rather than four rows apart. Block rows in parallel (independent), each read row by row;
  // the counts per block row and fill part ride along (slot `none` counts nothing used).
  std::vector<uint16_t>& bucket = scratch.bucket;
  bucket.resize(size_t(blocks_x) * size_t(blocks_y) * kBlockPixels);
  const size_t part_stride = size_t(total_buckets) + 1;
  const size_t row_stride = kFillParts * part_stride;
  std::vector<uint32_t> row_counts(size_t(blocks_y) * row_stride, 0);
  const bool ragged = in.width % kQueueBlock != 0 || in.height % kQueueBlock != 0;
  const BucketCoder coder{in.map, hi, scale, in.buckets, background};
  const int width = in.width;
  tbb::parallel_for(0, blocks_y, [&](int block_y) {
    uint32_t* counts = row_counts.data() + size_t(block_y) * row_stride;
    const uint8_t* part = scratch.part.data() + size_t(block_y) * size_t(blocks_x);
    uint16_t* out = bucket.data() + size_t(block_y) * size_t(blocks_x) * kBlockPixels;
    if (ragged) std::fill(out, out + size_t(blocks_x) * kBlockPixels, none);  // the store is reused
    std::vector<float> expanded(grid.scale > 1 ? size_t(in.width) : 0);  // a buffer row at frame width
    std::vector<uint16_t> code(size_t(in.width));
    const float* expanded_from = nullptr;
    const int y_end = std::min(in.height, (block_y + 1) * kQueueBlock);
    for (int y = block_y * kQueueBlock; y < y_end; ++y) {
      const float* p_feat = grid.row(y);
      if (grid.scale > 1) {
        if (p_feat != expanded_from)
          for (int x = 0; x < in.width; ++x) expanded[size_t(x)] = p_feat[grid.column[size_t(x)]];
        expanded_from = p_feat;
        p_feat = expanded.data();
      }
      // The codes of one row, branch-free (vectorised) ...
      coder.codes(p_feat, in.level + size_t(y) * size_t(in.width), code.data(), in.width);
      // ... then stored block-major and counted (the width in a local: the counts' stores
      // may alias `in`, and reloading it after each one stalled this loop).
      uint16_t* out_row = out + (y % kQueueBlock) * kQueueBlock;
      for (int x = 0; x < width; ++x) {
        const uint16_t b = code[size_t(x)];
        out_row[(x / kQueueBlock) * kBlockPixels + x % kQueueBlock] = b;
        ++counts[size_t(part[x / kQueueBlock]) * part_stride + b];
      }
    }
  });

  // Bucket b of part p starts after bucket b of every earlier part.
  std::vector<uint32_t> part_count(kFillParts * part_stride, 0);
  for (int by = 0; by < blocks_y; ++by)
    for (size_t i = 0; i < row_stride; ++i) part_count[i] += row_counts[size_t(by) * row_stride + i];
  RayQueue q;
  q.width = in.width;
  q.bucket_begin.assign(size_t(total_buckets) + 1, 0);
  std::vector<uint32_t> fill(kFillParts * part_stride, 0);
  for (int b = 0; b < total_buckets; ++b) {
    uint32_t at = q.bucket_begin[size_t(b)];
    for (int p = 0; p < kFillParts; ++p) {
      fill[size_t(p) * part_stride + size_t(b)] = at;
      at += part_count[size_t(p) * part_stride + size_t(b)];
    }
    q.bucket_begin[size_t(b) + 1] = at;
  }
  q.pixels.resize(q.bucket_begin.back());
  // Fill block by block, the blocks in one seeded random order: each bucket then holds its
  // pixels grouped by 4x4 block (coherent packets), its blocks in random order (a cut-off
  // bucket leaves no hole), since a uniform permutation restricted to any subset of blocks
  // is a uniform permutation of that subset. One shuffle of the blocks replaces one per
  // bucket. The parts of the order fill side by side, each into its own slice of a bucket.
  tbb::parallel_for(0, kFillParts, [&](int p) {
    uint32_t* at = fill.data() + size_t(p) * part_stride;
    const size_t n = scratch.block_order.size();
    const size_t i0 = n * size_t(p) / kFillParts, i1 = n * size_t(p + 1) / kFillParts;
    constexpr size_t kPrefetch = 8;  // blocks ahead: the walk is random, its reads miss the cache
    for (size_t i = i0; i < i1; ++i) {
      if (i + kPrefetch < i1) __builtin_prefetch(bucket.data() + size_t(scratch.block_order[i + kPrefetch]) * kBlockPixels);
      const uint32_t block = scratch.block_order[i];
      const uint16_t* bb = bucket.data() + size_t(block) * kBlockPixels;
      const uint32_t bx = (block % uint32_t(blocks_x)) * kQueueBlock, by = (block / uint32_t(blocks_x)) * kQueueBlock;
      for (int k = 0; k < kBlockPixels; ++k) {
        const uint16_t b = bb[k];
        if (b != none) q.pixels[at[b]++] = (by + uint32_t(k / kQueueBlock)) * uint32_t(in.width) + bx + uint32_t(k % kQueueBlock);
      }
    }
  });
  return q;
}

std::vector<uint32_t> threshold_selection(const RayQueueInput& in) {
  check(in);
  const PFeatGrid grid(in);
  std::vector<uint32_t> out;
  for (int y = 0; y < in.height; ++y) {
    const float* p_feat = grid.row(y);
    for (int x = 0; x < in.width; ++x) {
      const size_t i = size_t(y) * size_t(in.width) + size_t(x);
      const float f = p_feat[grid.column[size_t(x)]];
      if (f >= 0.0f && (in.level[i] == 0 || in.map(f, pattern_priority(in.level[i])) > 0.0f)) out.push_back(uint32_t(i));
    }
  }
  return out;
}

}  // namespace hardline
