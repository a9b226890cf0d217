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
  const size_t n = size_t(in.width) * size_t(in.height);
  // Bucket 0: the base lattice; then the priority buckets; then, optionally, background.
  const int total_buckets = in.buckets + 1 + (in.background_last ? 1 : 0);
  float lo, hi;
  in.map.range(lo, hi);
  const float scale = hi > lo ? float(in.buckets) / (hi - lo) : 0.0f;
  std::vector<uint16_t> bucket(n);
  float p_patt[kPatternLevels];
  for (int l = 0; l < kPatternLevels; ++l) p_patt[l] = pattern_priority(l);
  // Each pixel's bucket, rows in parallel (independent); then one counting pass.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) {
      int b;
      if (in.p_feat[i] < 0.0f) {
        b = in.background_last ? total_buckets - 1 : 0xffff;
      } else if (in.level[i] == 0) {
        b = 0;
      } else {
        const float p = in.map(in.p_feat[i], p_patt[in.level[i]]);
        // Highest priority first: bucket 1 holds the top of the range.
        b = 1 + std::clamp(int((hi - p) * scale), 0, in.buckets - 1);
      }
      bucket[i] = uint16_t(b);
    }
  });
  std::vector<uint32_t> count(size_t(total_buckets) + 1, 0);
  for (size_t i = 0; i < n; ++i)
    if (bucket[i] != 0xffff) ++count[size_t(bucket[i]) + 1];
  RayQueue q;
  q.width = in.width;
  q.bucket_begin.assign(size_t(total_buckets) + 1, 0);
  for (int b = 0; b < total_buckets; ++b) q.bucket_begin[size_t(b) + 1] = q.bucket_begin[size_t(b)] + count[size_t(b) + 1];
  q.pixels.resize(q.bucket_begin.back());
  // Fill in block-major order, so each bucket holds its pixels grouped by block, and note
  // where each bucket's run of one block starts.
  std::vector<uint32_t> fill(q.bucket_begin.begin(), q.bucket_begin.end() - 1);
  std::vector<std::vector<uint32_t>> runs{size_t(total_buckets)};
  std::vector<uint32_t> last_block(size_t(total_buckets), ~0u);
  uint32_t block = 0;
  for (int by = 0; by < in.height; by += kQueueBlock)
    for (int bx = 0; bx < in.width; bx += kQueueBlock, ++block)
      for (int y = by; y < std::min(by + kQueueBlock, in.height); ++y) {
        const size_t row = size_t(y) * size_t(in.width);
        for (int x = bx; x < std::min(bx + kQueueBlock, in.width); ++x) {
          const uint16_t b = bucket[row + size_t(x)];
          if (b == 0xffff) continue;
          if (last_block[b] != block) {
            last_block[b] = block;
            runs[b].push_back(fill[b]);
          }
          q.pixels[fill[b]++] = uint32_t(row + size_t(x));
        }
      }
  // Fisher-Yates over each bucket's block runs, one stream per bucket.
  std::vector<uint32_t> shuffled;
  for (int b = 0; b < total_buckets; ++b) {
    std::vector<uint32_t>& run_start = runs[size_t(b)];
    const uint32_t begin = q.bucket_begin[size_t(b)], end = q.bucket_begin[size_t(b) + 1];
    const size_t n_runs = run_start.size();
    run_start.push_back(end);
    std::vector<uint32_t> order(n_runs);
    for (uint32_t r = 0; r < n_runs; ++r) order[r] = r;
    Pcg32 rng(uint64_t(in.seed) * 1000003ull + uint64_t(b));
    for (uint32_t i = uint32_t(n_runs); i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
    shuffled.clear();
    for (uint32_t r : order)
      shuffled.insert(shuffled.end(), q.pixels.begin() + run_start[r], q.pixels.begin() + run_start[r + 1]);
    std::copy(shuffled.begin(), shuffled.end(), q.pixels.begin() + begin);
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
