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
}

}  // namespace

int RayQueue::buckets_done(size_t done) const {
  int b = 0;
  while (b < buckets() && bucket_begin[size_t(b) + 1] <= done) ++b;
  return b;
}

RayQueue build_ray_queue(const RayQueueInput& in) {
  check(in);
  // Bucket 0: the base lattice; then the priority buckets; then, optionally, background.
  const int total_buckets = in.buckets + 1 + (in.background_last ? 1 : 0);
  float lo, hi;
  in.map.range(lo, hi);
  const float scale = hi > lo ? float(in.buckets) / (hi - lo) : 0.0f;
  // Each pixel's bucket, stored block-major (the 16 pixels of a 4x4 block side by side), so
  // the fill below, which visits blocks in random order, reads one cache line per block
  // rather than four rows apart. Block rows in parallel (independent); then one counting pass.
  const int blocks_x = (in.width + kQueueBlock - 1) / kQueueBlock;
  const int blocks_y = (in.height + kQueueBlock - 1) / kQueueBlock;
  constexpr int kBlockPixels = kQueueBlock * kQueueBlock;
  constexpr uint16_t kNone = 0xffff;  // background without a bucket, or outside the frame
  std::vector<uint16_t> bucket(size_t(blocks_x) * size_t(blocks_y) * kBlockPixels, kNone);
  float p_patt[kPatternLevels];
  for (int l = 0; l < kPatternLevels; ++l) p_patt[l] = pattern_priority(l);
  // Per block row counts, summed after: the counting pass rides along with the bucketing.
  const size_t count_stride = size_t(total_buckets);
  std::vector<uint32_t> row_counts(size_t(blocks_y) * count_stride, 0);
  tbb::parallel_for(0, blocks_y, [&](int block_y) {
    uint32_t* counts = row_counts.data() + size_t(block_y) * count_stride;
    const int by = block_y * kQueueBlock;
    uint16_t* out = bucket.data() + size_t(block_y) * size_t(blocks_x) * kBlockPixels;
    for (int bx = 0; bx < in.width; bx += kQueueBlock, out += kBlockPixels)  // written in order
      for (int k = 0; k < kBlockPixels; ++k) {
        const int x = bx + k % kQueueBlock, y = by + k / kQueueBlock;
        if (x >= in.width || y >= in.height) continue;  // stays kNone
        const size_t i = size_t(y) * size_t(in.width) + size_t(x);
        int b;
        if (in.p_feat[i] < 0.0f) {
          b = in.background_last ? total_buckets - 1 : kNone;
        } else if (in.level[i] == 0) {
          b = 0;
        } else {
          const float p = in.map(in.p_feat[i], p_patt[in.level[i]]);
          // Highest priority first: bucket 1 holds the top of the range.
          b = 1 + std::clamp(int((hi - p) * scale), 0, in.buckets - 1);
        }
        out[k] = uint16_t(b);
        if (b != kNone) ++counts[b];
      }
  });
  std::vector<uint32_t> count(size_t(total_buckets) + 1, 0);
  for (int by = 0; by < blocks_y; ++by)
    for (size_t b = 0; b < count_stride; ++b) count[b + 1] += row_counts[size_t(by) * count_stride + b];
  RayQueue q;
  q.width = in.width;
  q.bucket_begin.assign(size_t(total_buckets) + 1, 0);
  for (int b = 0; b < total_buckets; ++b) q.bucket_begin[size_t(b) + 1] = q.bucket_begin[size_t(b)] + count[size_t(b) + 1];
  q.pixels.resize(q.bucket_begin.back());
  // Fill block by block, the blocks in one seeded random order: each bucket then holds its
  // pixels grouped by 4x4 block (coherent packets), its blocks in random order (a cut-off
  // bucket leaves no hole), since a uniform permutation restricted to any subset of blocks
  // is a uniform permutation of that subset. One shuffle of the blocks replaces one per bucket.
  std::vector<uint32_t> block_order(size_t(blocks_x) * size_t(blocks_y));
  for (uint32_t k = 0; k < block_order.size(); ++k) block_order[k] = k;
  Pcg32 rng(uint64_t(in.seed) * 1000003ull + 7ull);
  for (uint32_t k = uint32_t(block_order.size()); k > 1; --k) std::swap(block_order[k - 1], block_order[rng.below(k)]);
  std::vector<uint32_t> fill(q.bucket_begin.begin(), q.bucket_begin.end() - 1);
  constexpr size_t kPrefetch = 8;  // blocks ahead: the walk is random, its reads miss the cache
  for (size_t i = 0; i < block_order.size(); ++i) {
    if (i + kPrefetch < block_order.size())
      __builtin_prefetch(bucket.data() + size_t(block_order[i + kPrefetch]) * kBlockPixels);
    const uint32_t block = block_order[i];
    const uint16_t* bb = bucket.data() + size_t(block) * kBlockPixels;
    const uint32_t bx = (block % uint32_t(blocks_x)) * kQueueBlock, by = (block / uint32_t(blocks_x)) * kQueueBlock;
    for (int k = 0; k < kBlockPixels; ++k) {
      const uint16_t b = bb[k];
      if (b != kNone) q.pixels[fill[b]++] = (by + uint32_t(k / kQueueBlock)) * uint32_t(in.width) + bx + uint32_t(k % kQueueBlock);
    }
  }
  return q;
}

std::vector<uint32_t> threshold_selection(const RayQueueInput& in) {
  check(in);
  std::vector<uint32_t> out;
  const size_t n = size_t(in.width) * size_t(in.height);
  for (size_t i = 0; i < n; ++i)
    if (in.p_feat[i] >= 0.0f && (in.level[i] == 0 || in.map(in.p_feat[i], pattern_priority(in.level[i])) > 0.0f))
      out.push_back(uint32_t(i));
  return out;
}

}  // namespace hardline
