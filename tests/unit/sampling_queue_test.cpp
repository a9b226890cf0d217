#include <algorithm>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "sampling/fractal_pattern.h"
#include "sampling/priority.h"
#include "sampling/ray_queue.h"

namespace hardline {
namespace {

TEST(Priority, DefaultMapIsMonotoneInFeatureAndPatternPriority) {
  const PriorityMap m;
  for (int i = 0; i <= 20; ++i)
    for (int j = 0; j < 20; ++j) {
      const float a = float(i) / 20, b = float(j) / 20, b2 = float(j + 1) / 20;
      EXPECT_LE(m(a, b), m(a, b2));
      EXPECT_LE(m(b, a), m(b2, a));
    }
  EXPECT_FLOAT_EQ(m(0.0f, 0.0f), m.a00);
}

// The volume default weighs the pattern more against the lines, but threshold mode traces the
// same pattern levels of homogeneous areas (p_feat 0) as with the mesh default.
TEST(Priority, VolumeDefaultKeepsHomogeneousLevelsAndWeighsThePatternMore) {
  const PriorityMap mesh = default_priority_map(false), volume = default_priority_map(true);
  EXPECT_FLOAT_EQ(mesh.a01, PriorityMap{}.a01);
  for (int level = 0; level < kPatternLevels; ++level) {
    const float p = pattern_priority(level);
    EXPECT_EQ(mesh(0.0f, p) > 0.0f, volume(0.0f, p) > 0.0f) << "level " << level;
  }
  // A full-priority line one pattern level down: ahead of a homogeneous pixel of the same
  // level in both, by a smaller share of a level's step for volumes.
  const float step = pattern_priority(0) - pattern_priority(1);
  auto lead = [&](const PriorityMap& m) { return (m(1.0f, 0.5f) - m(0.0f, 0.5f)) / (m(0.0f, 0.5f + step) - m(0.0f, 0.5f)); };
  EXPECT_GT(lead(volume), 0.0f);
  EXPECT_LT(lead(volume), lead(mesh));
}

TEST(Priority, ParseAlpha) {
  const PriorityMap m = parse_alpha("-0.2,0.6,0.4,0.5,0.1,0");
  EXPECT_FLOAT_EQ(m.a00, -0.2f);
  EXPECT_FLOAT_EQ(m.a20, 0.1f);
  EXPECT_THROW(parse_alpha("1,2,3"), std::invalid_argument);
  EXPECT_THROW(parse_alpha("1,2,3,4,5,nan"), std::invalid_argument);
}

struct Frame {
  int w, h;
  FractalPattern pattern;
  std::vector<float> p_feat;
};

Frame make_frame(int w, int h, uint32_t seed) {
  Frame f{w, h, make_fractal_pattern(w, h), std::vector<float>(size_t(w) * size_t(h))};
  std::mt19937 rng(seed);
  for (auto& p : f.p_feat) {
    const uint32_t r = rng() % 10;
    p = r == 0 ? -1.0f : r < 3 ? 1.0f : r < 5 ? 0.5f : 0.0f;  // background, features, homogeneous
  }
  return f;
}

RayQueueInput input(const Frame& f, uint32_t seed) {
  RayQueueInput in;
  in.width = f.w;
  in.height = f.h;
  in.p_feat = f.p_feat.data();
  in.level = f.pattern.level.data();
  in.seed = seed;
  return in;
}

// The input of a w x h frame whose p_feat is `grid`, a buffer of cells `scale` pixels a side
// (make_frame at the frame's size over the scale, rounded up).
RayQueueInput grid_input(const Frame& grid, int w, int h, int scale, uint32_t seed) {
  RayQueueInput in;
  in.width = w;
  in.height = h;
  in.p_feat = grid.p_feat.data();
  in.p_feat_scale = scale;
  in.seed = seed;
  return in;
}

TEST(RayQueue, IsAPermutationOfTheNonBackgroundPixels) {
  const Frame f = make_frame(61, 45, 3);
  const RayQueue q = build_ray_queue(input(f, 9));
  std::set<uint32_t> seen(q.pixels.begin(), q.pixels.end());
  EXPECT_EQ(seen.size(), q.pixels.size());
  size_t expected = 0;
  for (size_t i = 0; i < f.p_feat.size(); ++i) {
    if (f.p_feat[i] >= 0.0f) ++expected;
    EXPECT_EQ(seen.count(uint32_t(i)), f.p_feat[i] >= 0.0f ? 1u : 0u) << "background pixels never get a ray";
  }
  EXPECT_EQ(q.pixels.size(), expected);
  EXPECT_EQ(q.buckets(), kDefaultBuckets + 1);
}

TEST(RayQueue, BaseLatticeFirstThenBucketsInPriorityOrder) {
  const Frame f = make_frame(64, 48, 5);
  const RayQueueInput in = input(f, 1);
  const RayQueue q = build_ray_queue(in);
  for (uint32_t i = q.bucket_begin[0]; i < q.bucket_begin[1]; ++i) EXPECT_EQ(f.pattern.level[q.pixels[i]], 0);
  float prev_max = 1e9f;
  for (int b = 1; b < q.buckets(); ++b) {
    float lo = 1e9f, hi = -1e9f;
    for (uint32_t i = q.bucket_begin[size_t(b)]; i < q.bucket_begin[size_t(b) + 1]; ++i) {
      const uint32_t p = q.pixels[i];
      EXPECT_NE(f.pattern.level[p], 0);
      const float pr = in.map(f.p_feat[p], pattern_priority(f.pattern.level[p]));
      lo = std::min(lo, pr);
      hi = std::max(hi, pr);
    }
    if (lo > hi) continue;  // empty bucket
    EXPECT_LE(hi, prev_max + 1e-6f) << "bucket " << b;
    prev_max = lo;
  }
}

// The base lattice goes coarse to fine: its point (8i, 8j) in the step of (i, j)'s level in
// the pattern, so that the first quarter of an object's lattice is the 16-pixel lattice and
// the first half that and its square centres; each step in the seeded order. The same
// queue from the level array and from the pattern itself, per pixel and per 8x8 block.
TEST(RayQueue, TheBaseLatticeGoesCoarseToFine) {
  const int w = 200, h = 130;
  std::vector<float> object(size_t(w) * size_t(h), 0.0f);  // every pixel an object pixel
  const FractalPattern pattern = make_fractal_pattern(w, h);
  RayQueueInput in;
  in.width = w;
  in.height = h;
  in.p_feat = object.data();
  in.level = pattern.level.data();
  in.seed = 8;
  const RayQueue q = build_ray_queue(in);
  in.level = nullptr;
  EXPECT_EQ(build_ray_queue(in).pixels, q.pixels);
  std::vector<float> cells(size_t((w + 7) / 8) * size_t((h + 7) / 8), 0.0f);
  RayQueueInput blocks = in;
  blocks.p_feat = cells.data();
  blocks.p_feat_scale = 8;
  const RayQueue qb = build_ray_queue(blocks);
  for (const RayQueue* queue : {&q, &qb}) {
    const size_t n = queue->bucket_begin[1];
    ASSERT_EQ(n, size_t((w + 7) / 8) * size_t((h + 7) / 8));
    std::vector<int> step(n);
    for (size_t k = 0; k < n; ++k) {
      const uint32_t x = queue->pixels[k] % uint32_t(w), y = queue->pixels[k] / uint32_t(w);
      ASSERT_EQ(x % 8 + y % 8, 0u);
      step[k] = pattern_level(int(x / 8), int(y / 8));
    }
    EXPECT_TRUE(std::is_sorted(step.begin(), step.end()));
    const size_t sixteen = size_t((w + 15) / 16) * size_t((h + 15) / 16);
    for (size_t k = 0; k < n; ++k) {
      const uint32_t x = queue->pixels[k] % uint32_t(w), y = queue->pixels[k] / uint32_t(w);
      EXPECT_EQ(k < sixteen, x % 16 == 0 && y % 16 == 0) << k;
    }
    // The last step (half the lattice) is not in scan order.
    EXPECT_FALSE(std::is_sorted(queue->pixels.begin() + std::ptrdiff_t(n / 2), queue->pixels.begin() + std::ptrdiff_t(n)));
  }
  // In one step: the same lattice, the steps' order gone.
  in.base_steps = 1;
  const RayQueue flat = build_ray_queue(in);
  EXPECT_EQ(flat.bucket_begin, q.bucket_begin);
  EXPECT_EQ(std::set<uint32_t>(flat.pixels.begin(), flat.pixels.begin() + flat.bucket_begin[1]),
            std::set<uint32_t>(q.pixels.begin(), q.pixels.begin() + q.bucket_begin[1]));
  EXPECT_NE(flat.pixels, q.pixels);
  in.base_steps = 0;
  EXPECT_THROW(build_ray_queue(in), std::invalid_argument);
}

TEST(RayQueue, OrderIsReproducibleFromTheSeedAndRandomWithinBuckets) {
  const Frame f = make_frame(64, 48, 11);
  const RayQueue a = build_ray_queue(input(f, 42)), b = build_ray_queue(input(f, 42)), c = build_ray_queue(input(f, 43));
  EXPECT_EQ(a.pixels, b.pixels);
  EXPECT_NE(a.pixels, c.pixels);
  EXPECT_EQ(a.bucket_begin, c.bucket_begin);  // same buckets, other order inside them
  // Not in scan order: a cut-off bucket must not leave a hole at the bottom of the frame.
  size_t big = 1;
  for (size_t b = 1; b + 1 < a.bucket_begin.size(); ++b)
    if (a.bucket_begin[b + 1] - a.bucket_begin[b] > a.bucket_begin[big + 1] - a.bucket_begin[big]) big = b;
  const uint32_t b0 = a.bucket_begin[big], b1 = a.bucket_begin[big + 1];
  ASSERT_GT(b1 - b0, 10u);
  EXPECT_FALSE(std::is_sorted(a.pixels.begin() + b0, a.pixels.begin() + b1));
}

// The queue reads a feature buffer at its own resolution: the same queue as from the
// frame-sized copy of it, for ragged sizes too (the last cells are clamped, as at_frame does).
TEST(RayQueue, ACoarseFeatureGridGivesTheQueueOfItsFrameSizedCopy) {
  for (const int scale : {2, 3, 4}) {
    const int w = 70, h = 43;
    const int gw = (w + scale - 1) / scale, gh = (h + scale - 1) / scale;
    const Frame coarse = make_frame(gw, gh, 17);  // its p_feat is the grid
    Frame fine = make_frame(w, h, 1);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        fine.p_feat[size_t(y) * size_t(w) + size_t(x)] =
            coarse.p_feat[size_t(std::min(y / scale, gh - 1)) * size_t(gw) + size_t(std::min(x / scale, gw - 1))];
    RayQueueInput grid = input(fine, 5);
    grid.p_feat = coarse.p_feat.data();
    grid.p_feat_scale = scale;
    grid.p_feat_width = gw;
    grid.p_feat_height = gh;
    const RayQueue a = build_ray_queue(input(fine, 5)), b = build_ray_queue(grid);
    EXPECT_EQ(a.pixels, b.pixels) << "scale " << scale;
    EXPECT_EQ(a.bucket_begin, b.bucket_begin) << "scale " << scale;
    EXPECT_EQ(threshold_selection(input(fine, 5)), threshold_selection(grid)) << "scale " << scale;
  }
}

// A session's scratch carries the block order and bucket store from view to view; what it
// held before (another size, another seed) never shows in the next queue.
TEST(RayQueue, ReusedScratchGivesTheSameQueueAsAFreshOne) {
  RayQueueScratch scratch;
  const Frame big = make_frame(64, 48, 2), ragged = make_frame(61, 45, 3);
  for (const auto& [frame, seed] : {std::pair{&big, 1u}, {&ragged, 1u}, {&ragged, 2u}, {&big, 2u}, {&big, 2u}}) {
    const RayQueue fresh = build_ray_queue(input(*frame, seed));
    const RayQueue reused = build_ray_queue(input(*frame, seed), &scratch);
    EXPECT_EQ(fresh.pixels, reused.pixels);
    EXPECT_EQ(fresh.bucket_begin, reused.bucket_begin);
  }
}

// Without a level array the queue uses the paper's pattern itself; on a buffer whose cells
// cover whole 4x4 blocks it then buckets a block at a time: the same queue, edge blocks,
// background in the last bucket or not, and other scales included.
// Also with 3 buckets, where several levels of a block share one (its pixels then go in
// scan order, not level by level), and with a prefix of the buckets written.
TEST(RayQueue, ThePatternItselfGivesTheQueueOfItsLevelArray) {
  for (const auto& [w, h] : {std::pair{64, 48}, {70, 43}, {33, 17}})
    for (const int scale : {1, 2, 4, 8, 12})
      for (const auto& [background_last, buckets, eager] :
           {std::tuple{false, kDefaultBuckets, SIZE_MAX}, {true, kDefaultBuckets, SIZE_MAX}, {false, 3, SIZE_MAX},
            {true, 3, SIZE_MAX}, {false, kDefaultBuckets, size_t(300)}, {false, 3, size_t(300)}}) {
        const int gw = (w + scale - 1) / scale, gh = (h + scale - 1) / scale;
        const Frame coarse = make_frame(gw, gh, uint32_t(w * scale));
        const FractalPattern pattern = make_fractal_pattern(w, h);
        RayQueueInput in = grid_input(coarse, w, h, scale, 3);
        in.background_last = background_last;
        in.buckets = buckets;
        in.eager_rays = eager;
        in.level = pattern.level.data();
        const RayQueue given = build_ray_queue(in);
        in.level = nullptr;
        RayQueueScratch scratch;
        const RayQueue itself = build_ray_queue(in, &scratch);
        const std::string what = std::to_string(w) + "x" + std::to_string(h) + " scale " + std::to_string(scale) +
                                 (background_last ? " background last" : "") + " buckets " + std::to_string(buckets) +
                                 (eager < SIZE_MAX ? " eager" : "");
        ASSERT_EQ(given.filled, itself.filled) << what;
        EXPECT_TRUE(std::equal(given.pixels.begin(), given.pixels.begin() + std::ptrdiff_t(given.filled),
                               itself.pixels.begin()))
            << what;
        EXPECT_EQ(given.bucket_begin, itself.bucket_begin) << what;
        const std::vector<uint32_t> selected_itself = threshold_selection(in);
        in.level = pattern.level.data();
        EXPECT_EQ(threshold_selection(in), selected_itself) << what;
      }
}

// A bucket's pixels of one block are one run of the queue (they trace as one packet): 4x4
// blocks, 8x8 on a buffer of 8-pixel cells.
TEST(RayQueue, ABucketsPixelsOfOneBlockAreOneRun) {
  for (const auto& [scale, unit] : {std::pair{4, 4}, {8, 8}, {12, 4}, {16, 8}}) {
    const int w = 70, h = 43;
    const int gw = (w + scale - 1) / scale, gh = (h + scale - 1) / scale;
    const Frame coarse = make_frame(gw, gh, uint32_t(scale));
    const RayQueue q = build_ray_queue(grid_input(coarse, w, h, scale, 4));
    for (int b = 0; b < q.buckets(); ++b) {
      std::set<uint32_t> done;  // blocks whose run has ended
      uint32_t current = UINT32_MAX;
      for (uint32_t i = q.bucket_begin[size_t(b)]; i < q.bucket_begin[size_t(b) + 1]; ++i) {
        const uint32_t px = q.pixels[i];
        const uint32_t block = (px / uint32_t(w)) / uint32_t(unit) * 1000u + (px % uint32_t(w)) / uint32_t(unit);
        if (block == current) continue;
        ASSERT_EQ(done.count(block), 0u) << "scale " << scale << " bucket " << b << ": block " << block << " split";
        if (current != UINT32_MAX) done.insert(current);
        current = block;
      }
    }
  }
}

// Blocks shuffled in groups (a volume's queue): the same buckets holding the same pixels,
// reproducible from the seed, a bucket's pixels of one group one run, and the groups not in
// scan order; ragged frame sizes too.
TEST(RayQueue, GroupedBlocksKeepTheBucketsAndRunByGroup) {
  for (const auto& [scale, group] : {std::pair{1, 16}, {4, 32}, {8, 64}, {8, 20}}) {
    const int w = 150, h = 101;
    const int gw = (w + scale - 1) / scale, gh = (h + scale - 1) / scale;
    const Frame coarse = make_frame(gw, gh, uint32_t(scale + group));
    RayQueueInput in = scale == 1 ? input(coarse, 5) : grid_input(coarse, w, h, scale, 5);
    const RayQueue single = build_ray_queue(in);
    in.group_px = group;
    const RayQueue grouped = build_ray_queue(in), again = build_ray_queue(in);
    EXPECT_EQ(grouped.pixels, again.pixels);
    ASSERT_EQ(grouped.bucket_begin, single.bucket_begin);
    const int unit = scale % 8 == 0 ? 8 : 4, side = std::max(1, group / unit) * unit;  // whole blocks
    for (int b = 0; b < grouped.buckets(); ++b) {
      const auto b0 = grouped.pixels.begin() + grouped.bucket_begin[size_t(b)];
      const auto b1 = grouped.pixels.begin() + grouped.bucket_begin[size_t(b) + 1];
      EXPECT_EQ(std::set<uint32_t>(b0, b1), std::set<uint32_t>(single.pixels.begin() + grouped.bucket_begin[size_t(b)],
                                                               single.pixels.begin() + grouped.bucket_begin[size_t(b) + 1]))
          << "bucket " << b;
      std::set<uint32_t> done;
      uint32_t current = UINT32_MAX;
      std::vector<uint32_t> order;
      for (auto it = b0; it != b1; ++it) {
        const uint32_t g = (*it / uint32_t(w)) / uint32_t(side) * 1000u + (*it % uint32_t(w)) / uint32_t(side);
        if (g == current) continue;
        ASSERT_EQ(done.count(g), 0u) << "scale " << scale << " group " << group << " bucket " << b << ": group " << g << " split";
        if (current != UINT32_MAX) done.insert(current);
        current = g;
        order.push_back(g);
      }
      if (b == 0) {
        EXPECT_FALSE(std::is_sorted(order.begin(), order.end())) << "the lattice's groups in scan order";
      }
    }
  }
}

// Built with eager_rays, a queue writes the buckets holding that many rays (the base
// lattice's at least) and leaves the rest to complete_ray_queue, which makes it the queue
// built whole, without touching rays queued again after its end.
TEST(RayQueue, AnEagerPrefixCompletesToTheWholeQueue) {
  for (const int scale : {1, 4, 8}) {
    const int w = 70, h = 43;
    const int gw = (w + scale - 1) / scale, gh = (h + scale - 1) / scale;
    const Frame coarse = make_frame(gw, gh, uint32_t(scale + 30));
    RayQueueInput in = grid_input(coarse, w, h, scale, 6);
    const RayQueue whole = build_ray_queue(in);
    EXPECT_EQ(whole.filled, whole.pixels.size());
    for (const size_t eager : {size_t(0), size_t(1), size_t(200), whole.pixels.size() / 2, whole.pixels.size() + 5}) {
      in.eager_rays = eager;
      RayQueueScratch scratch;
      RayQueue q = build_ray_queue(in, &scratch);
      const std::string what = "scale " + std::to_string(scale) + " eager " + std::to_string(eager);
      EXPECT_EQ(q.bucket_begin, whole.bucket_begin) << what;
      ASSERT_EQ(q.pixels.size(), whole.pixels.size()) << what;
      EXPECT_GE(q.filled, std::min(eager, whole.pixels.size())) << what;
      EXPECT_GE(q.filled, size_t(whole.bucket_begin[1])) << what << ": the base lattice always";
      EXPECT_NE(std::find(q.bucket_begin.begin(), q.bucket_begin.end(), uint32_t(q.filled)), q.bucket_begin.end())
          << what << ": a bucket boundary";
      EXPECT_TRUE(std::equal(q.pixels.begin(), q.pixels.begin() + std::ptrdiff_t(q.filled), whole.pixels.begin())) << what;
      q.pixels.push_back(7);  // a ray queued again
      complete_ray_queue(in, &scratch, q.pixels, q.filled);
      EXPECT_EQ(q.filled, whole.pixels.size()) << what;
      EXPECT_TRUE(std::equal(whole.pixels.begin(), whole.pixels.end(), q.pixels.begin())) << what;
      EXPECT_EQ(q.pixels.back(), 7u) << what;
    }
  }
}

TEST(RayQueue, ThresholdModeTracesRaysAbovezero) {
  const Frame f = make_frame(40, 40, 2);
  RayQueueInput in = input(f, 1);
  const std::vector<uint32_t> sel = threshold_selection(in);
  for (uint32_t p : sel) {
    EXPECT_GE(f.p_feat[p], 0.0f);
    if (f.pattern.level[p] != 0) {
      EXPECT_GT(in.map(f.p_feat[p], pattern_priority(f.pattern.level[p])), 0.0f);
    }
  }
  in.map.a00 = -2.0f;  // a higher threshold keeps only the base lattice
  for (uint32_t p : threshold_selection(in)) EXPECT_EQ(f.pattern.level[p], 0);
}

}  // namespace
}  // namespace hardline
