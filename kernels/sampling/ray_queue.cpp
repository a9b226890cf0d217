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
  if (in.width <= 0 || in.height <= 0 || !in.p_feat)
    throw std::invalid_argument("ray queue: needs a frame size and p_feat");
  if (in.buckets < 1 || in.buckets > 4096)
    throw std::invalid_argument("ray queue: buckets must be in [1, 4096], got " + std::to_string(in.buckets));
  if (in.p_feat_scale < 1 || in.p_feat_width < 0 || in.p_feat_height < 0)
    throw std::invalid_argument("ray queue: the p_feat grid needs a scale >= 1 and a non-negative size");
  if (in.base_steps < 1 || in.base_steps > kPatternLevels)
    throw std::invalid_argument("ray queue: base_steps must be in [1, " + std::to_string(kPatternLevels) + "], got " +
                                std::to_string(in.base_steps));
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

// Seeded shuffle of the blocks in square groups of `group` a side (the blocks of a group in
// scan order), and each block's part of it: made once per size, seed and grouping.
void prepare_block_order(RayQueueScratch& s, int blocks_x, int blocks_y, uint32_t seed, int group) {
  if (s.blocks_x == blocks_x && s.blocks_y == blocks_y && s.seed == seed && s.group == group && !s.block_order.empty()) return;
  const size_t n = size_t(blocks_x) * size_t(blocks_y);
  s.block_order.resize(n);
  Pcg32 rng(uint64_t(seed) * 1000003ull + 7ull);
  const int gx = (blocks_x + group - 1) / group, gy = (blocks_y + group - 1) / group;
  std::vector<uint32_t> groups(size_t(gx) * size_t(gy));
  for (uint32_t k = 0; k < groups.size(); ++k) groups[k] = k;
  for (uint32_t k = uint32_t(groups.size()); k > 1; --k) std::swap(groups[k - 1], groups[rng.below(k)]);
  size_t at = 0;
  for (const uint32_t g : groups) {
    const int x0 = int(g % uint32_t(gx)) * group, y0 = int(g / uint32_t(gx)) * group;
    for (int y = y0; y < std::min(blocks_y, y0 + group); ++y)
      for (int x = x0; x < std::min(blocks_x, x0 + group); ++x) s.block_order[at++] = uint32_t(y) * uint32_t(blocks_x) + uint32_t(x);
  }
  s.part.resize(n);
  for (int p = 0; p < kFillParts; ++p)
    for (size_t i = n * size_t(p) / kFillParts; i < n * size_t(p + 1) / kFillParts; ++i)
      s.part[s.block_order[i]] = uint8_t(p);
  s.blocks_x = blocks_x;
  s.blocks_y = blocks_y;
  s.seed = seed;
  s.group = group;
}

// A pixel's bucket from its p_feat and pattern level, for a row at a time. Plain values
// and a loop without branches, so that the compiler vectorises it. Codes [0, base_steps)
// are the base lattice's steps, coarse to fine; code() gives a level-0 pixel the last one,
// and the points on the 8-pixel lattice get theirs from base_code().
struct BucketCoder {
  PriorityMap map;
  float hi, scale;  // the map's top, and buckets per unit of priority
  int buckets;
  int background;   // the code of a background pixel
  int base_steps;
  uint16_t code(float f, int l) const {
    const float p = map(f, pattern_priority(l));
    // Highest priority first: the first bucket after the lattice holds the top of the range.
    // Not std::clamp: its references keep the loop below scalar.
    const int q = std::min(std::max(int((hi - p) * scale), 0), buckets - 1);
    const int b = l == 0 ? base_steps - 1 : base_steps + q;
    return uint16_t(f < 0.0f ? background : b);
  }
  // The step of an object pixel of level 0 at (x, y): its level in the pattern one period up,
  // the coarser levels merged into the first step.
  uint16_t base_code(int x, int y) const {
    if (((x | y) & (kPatternBase - 1)) != 0) return uint16_t(base_steps - 1);
    return uint16_t(std::max(0, pattern_level(x / kPatternBase, y / kPatternBase) - (kPatternLevels - base_steps)));
  }
  void codes(const float* __restrict p_feat, const uint8_t* __restrict level, uint16_t* __restrict out, int n) const {
    const BucketCoder c = *this;  // a local copy: read through `this`, the loop stayed scalar
    for (int x = 0; x < n; ++x) out[x] = c.code(p_feat[x], level[x]);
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
  const PFeatGrid grid(in);
  // The block shuffled as a unit: 4x4, or 8x8 (one period of the pattern) on a buffer whose
  // cells are a multiple of 8 pixels a side, the 1/8 a session plans at when short of time:
  // a quarter of the blocks to count, shuffle and visit, which is where the queue's time goes.
  const int shift = grid.scale % kQueueBlockCoarse == 0 ? 3 : 2;
  const int unit = 1 << shift, unit_pixels = unit * unit;
  const int blocks_x = (in.width + unit - 1) >> shift;
  const int blocks_y = (in.height + unit - 1) >> shift;
  const int group = std::max(1, in.group_px / unit);
  prepare_block_order(scratch, blocks_x, blocks_y, in.seed, group);
  // The base lattice's steps (one for grouped blocks); then the priority buckets; then,
  // optionally, background. The steps are merged into one bucket at the end.
  const int base_steps = group > 1 ? 1 : in.base_steps;
  const int total_buckets = in.buckets + base_steps + (in.background_last ? 1 : 0);
  const uint16_t none = uint16_t(total_buckets);  // background without a bucket, or outside the frame
  float lo, hi;
  in.map.range(lo, hi);
  const float scale = hi > lo ? float(in.buckets) / (hi - lo) : 0.0f;
  const uint16_t background = in.background_last ? uint16_t(total_buckets - 1) : none;
  const size_t part_stride = size_t(total_buckets) + 1;
  const size_t row_stride = kFillParts * part_stride;
  std::vector<uint32_t> row_counts(size_t(blocks_y) * row_stride, 0);
  const BucketCoder coder{in.map, hi, scale, in.buckets, background, base_steps};
  const int width = in.width, height = in.height;
  // Two ways to each block's codes, the same codes either way:
  //  - the paper's pattern (level null) on a buffer whose cells cover whole blocks (a scale
  //    that 4 divides, the usual 1/4 and 1/8): one p_feat per block and the pattern's period
  //    of 8 make a block's codes 7 evaluations, one per level, and nothing is stored;
  //  - otherwise every pixel's code, computed a row at a time and stored block-major.
  const bool per_block = in.level == nullptr && grid.scale % kQueueBlock == 0;
  const uint8_t* level = in.level;
  if (!level && !per_block) {  // the pattern's levels, made once per size
    if (scratch.pattern.width != width || scratch.pattern.height != height)
      scratch.pattern = make_fractal_pattern(width, height);
    level = scratch.pattern.level.data();
  }
  // The pattern's block layouts and how many pixels of each level each holds: four for 4x4
  // blocks, by block column and row parity; one for 8x8 blocks, the pattern's period.
  constexpr int kMaxUnitPixels = kQueueBlockCoarse * kQueueBlockCoarse;
  uint8_t layout[4][kMaxUnitPixels];
  uint8_t per_level[4][kPatternLevels] = {};
  for (int l = 0; l < 4; ++l)
    for (int k = 0; k < unit_pixels; ++k) {
      const int lx = (unit == kQueueBlock ? (l & 1) * unit : 0) + (k & (unit - 1));
      const int ly = (unit == kQueueBlock ? (l >> 1) * unit : 0) + (k >> shift);
      layout[l][k] = uint8_t(pattern_level(lx, ly));
      ++per_level[l][layout[l][k]];
    }
  // Per layout, each level's pixels in scan order: a block whose written buckets hold one
  // level each emits just those (at 45-60 fps the lattice and a level or two, of 64 pixels).
  uint8_t by_level_k[4][kMaxUnitPixels];
  uint8_t level_begin[4][kPatternLevels + 1];
  for (int l = 0; l < 4; ++l) {
    int at = 0;
    for (int level = 0; level < kPatternLevels; ++level) {
      level_begin[l][level] = uint8_t(at);
      for (int k = 0; k < unit_pixels; ++k)
        if (layout[l][k] == level) by_level_k[l][at++] = uint8_t(k);
    }
    level_begin[l][kPatternLevels] = uint8_t(at);
  }
  auto block_f = [&](int bx, int by) {  // the one p_feat of a block (per_block only)
    const int cx = std::min((bx << shift) / grid.scale, grid.width - 1);
    const int cy = std::min((by << shift) / grid.scale, grid.height - 1);
    return grid.values[size_t(cy) * size_t(grid.width) + size_t(cx)];
  };
  // A block's codes into `out` (`none` outside the frame), for the per-block way.
  auto block_codes = [&](int bx, int by, uint16_t* out) {
    const float f = block_f(bx, by);
    uint16_t by_level[kPatternLevels];
    for (int l = 0; l < kPatternLevels; ++l) by_level[l] = coder.code(f, l);
    const uint8_t* lay = layout[(bx & 1) | ((by & 1) << 1)];
    for (int k = 0; k < unit_pixels; ++k) {
      const int x = (bx << shift) + (k & (unit - 1)), y = (by << shift) + (k >> shift);
      out[k] = x < width && y < height ? (lay[k] == 0 && f >= 0.0f ? coder.base_code(x, y) : by_level[lay[k]]) : none;
    }
  };
  std::vector<uint16_t>& bucket = scratch.bucket;
  if (!per_block) bucket.resize(size_t(blocks_x) * size_t(blocks_y) * size_t(unit_pixels));
  const bool ragged = (width & (unit - 1)) != 0 || (height & (unit - 1)) != 0;
  // The counts per block row and fill part (slot `none` counts nothing used); the store,
  // where there is one, is block-major (the pixels of a block side by side), so the
  // fill, which visits blocks in random order, reads one cache line per block.
  tbb::parallel_for(0, blocks_y, [&](int block_y) {
    uint32_t* counts = row_counts.data() + size_t(block_y) * row_stride;
    const uint8_t* part = scratch.part.data() + size_t(block_y) * size_t(blocks_x);
    if (per_block) {
      const bool bottom = (block_y + 1) << shift > height;
      for (int bx = 0; bx < blocks_x; ++bx) {
        uint32_t* c = counts + size_t(part[bx]) * part_stride;
        if (bottom || (bx + 1) << shift > width) {  // an edge block: pixel by pixel
          uint16_t codes[kMaxUnitPixels];
          block_codes(bx, block_y, codes);
          for (int k = 0; k < unit_pixels; ++k) ++c[codes[k]];
          continue;
        }
        const float f = block_f(bx, block_y);
        if (f < 0.0f) {
          c[background] += uint32_t(unit_pixels);
          continue;
        }
        const uint8_t* n = per_level[(bx & 1) | ((block_y & 1) << 1)];
        if (n[0] > 0) c[coder.base_code(bx << shift, block_y << shift)] += n[0];  // at the block's corner
        for (int l = 1; l < kPatternLevels; ++l) c[coder.code(f, l)] += n[l];
      }
      return;
    }
    uint16_t* out = bucket.data() + size_t(block_y) * size_t(blocks_x) * size_t(unit_pixels);
    if (ragged) std::fill(out, out + size_t(blocks_x) * size_t(unit_pixels), none);  // the store is reused
    std::vector<float> expanded(grid.scale > 1 ? static_cast<size_t>(width) : 0);  // a buffer row at frame width
    std::vector<uint16_t> code(static_cast<size_t>(width));
    const float* expanded_from = nullptr;
    const int y_end = std::min(height, (block_y + 1) << shift);
    for (int y = block_y << shift; y < y_end; ++y) {
      const float* p_feat = grid.row(y);
      if (grid.scale > 1) {
        if (p_feat != expanded_from)
          for (int x = 0; x < width; ++x) expanded[size_t(x)] = p_feat[grid.column[size_t(x)]];
        expanded_from = p_feat;
        p_feat = expanded.data();
      }
      // The codes of one row, branch-free (vectorised), the lattice's steps on its rows ...
      const uint8_t* level_row = level + size_t(y) * size_t(width);
      coder.codes(p_feat, level_row, code.data(), width);
      if (base_steps > 1 && (y & (kPatternBase - 1)) == 0)
        for (int x = 0; x < width; x += kPatternBase)
          if (level_row[x] == 0 && code[size_t(x)] == base_steps - 1) code[size_t(x)] = coder.base_code(x, y);
      // ... then stored block-major and counted (the width in a local: the counts' stores
      // may alias `in`, and reloading it after each one stalled this loop).
      uint16_t* out_row = out + ((y & (unit - 1)) << shift);
      for (int x = 0; x < width; ++x) {
        const uint16_t b = code[size_t(x)];
        out_row[((x >> shift) * unit_pixels) + (x & (unit - 1))] = b;
        ++counts[size_t(part[x >> shift]) * part_stride + b];
      }
    }
  });

  // Bucket b of part p starts after bucket b of every earlier part.
  std::vector<uint32_t> part_count(kFillParts * part_stride, 0);
  for (int by = 0; by < blocks_y; ++by)
    for (size_t i = 0; i < row_stride; ++i) part_count[i] += row_counts[size_t(by) * row_stride + i];
  RayQueue q;
  q.width = width;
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
  // Only the buckets holding the first eager_rays positions, when asked (the base lattice's always).
  int written = total_buckets;
  if (in.eager_rays < q.pixels.size()) {
    written = base_steps;
    while (written < total_buckets && q.bucket_begin[size_t(written)] < in.eager_rays) ++written;
  }
  q.filled = q.bucket_begin[size_t(written)];
  // Fill block by block, the blocks in one seeded random order: each bucket then holds its
  // pixels grouped by block (coherent packets), its blocks in random order (a cut-off
  // bucket leaves no hole), since a uniform permutation restricted to any subset of blocks
  // is a uniform permutation of that subset. One shuffle of the blocks replaces one per
  // bucket. The parts of the order fill side by side, each into its own slice of a bucket.
  tbb::parallel_for(0, kFillParts, [&](int p) {
    uint32_t* at = fill.data() + size_t(p) * part_stride;
    const size_t n = scratch.block_order.size();
    const size_t i0 = n * size_t(p) / kFillParts, i1 = n * size_t(p + 1) / kFillParts;
    constexpr size_t kPrefetch = 8;  // blocks ahead: the walk is random, its reads miss the cache
    uint16_t computed[kMaxUnitPixels];
    for (size_t i = i0; i < i1; ++i) {
      const uint32_t block = scratch.block_order[i];
      const uint32_t bx = block % uint32_t(blocks_x), by = block / uint32_t(blocks_x);
      const uint32_t x0 = bx << shift, y0 = by << shift;
      auto pixel = [&](int k) { return (y0 + uint32_t(k >> shift)) * uint32_t(width) + x0 + uint32_t(k & (unit - 1)); };
      const uint16_t* bb;
      if (per_block) {
        const float f = block_f(int(bx), int(by));
        if (f < 0.0f && background == none) continue;  // nothing to queue
        if (f >= 0.0f && x0 + uint32_t(unit) <= uint32_t(width) && y0 + uint32_t(unit) <= uint32_t(height)) {
          const int lay = int((bx & 1) | ((by & 1) << 1));
          uint16_t code[kPatternLevels];
          code[0] = per_level[lay][0] > 0 ? coder.base_code(int(x0), int(y0)) : uint16_t(none);  // at the corner
          bool shared = false;  // two written levels in one bucket: their pixels interleave
          for (int l = 0; l < kPatternLevels; ++l) {
            if (l > 0) code[l] = coder.code(f, l);
            if (code[l] >= written) continue;
            for (int m = 0; m < l; ++m) shared |= code[m] == code[l];
          }
          if (!shared) {
            for (int l = 0; l < kPatternLevels; ++l) {
              if (code[l] >= written) continue;
              uint32_t& slot = at[code[l]];
              for (int j = level_begin[lay][l]; j < level_begin[lay][l + 1]; ++j) q.pixels[slot++] = pixel(by_level_k[lay][j]);
            }
            continue;
          }
        }
        block_codes(int(bx), int(by), computed);
        bb = computed;
      } else {
        if (i + kPrefetch < i1)
          __builtin_prefetch(bucket.data() + size_t(scratch.block_order[i + kPrefetch]) * size_t(unit_pixels));
        bb = bucket.data() + size_t(block) * size_t(unit_pixels);
      }
      for (int k = 0; k < unit_pixels; ++k) {
        const uint16_t b = bb[k];
        if (b < written) q.pixels[at[b]++] = pixel(k);
      }
    }
  });
  q.bucket_begin.erase(q.bucket_begin.begin() + 1, q.bucket_begin.begin() + base_steps);  // one base bucket
  return q;
}

void complete_ray_queue(const RayQueueInput& in, RayQueueScratch* scratch, std::vector<uint32_t>& pixels,
                        size_t& filled) {
  RayQueueInput whole_in = in;
  whole_in.eager_rays = SIZE_MAX;
  const RayQueue whole = build_ray_queue(whole_in, scratch);
  if (whole.pixels.size() > pixels.size() || filled > whole.pixels.size())
    throw std::logic_error("complete_ray_queue: the queue does not come from this input");
  std::copy(whole.pixels.begin() + std::ptrdiff_t(filled), whole.pixels.end(), pixels.begin() + std::ptrdiff_t(filled));
  filled = whole.pixels.size();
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
      const int l = in.level ? in.level[i] : pattern_level(x, y);
      if (f >= 0.0f && (l == 0 || in.map(f, pattern_priority(l)) > 0.0f)) out.push_back(uint32_t(i));
    }
  }
  return out;
}

}  // namespace hardline
