#include <cmath>
#include <functional>
#include <algorithm>
#include <atomic>
#include <cstring>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <gtest/gtest.h>

#include "reconstruct/fractal_reconstruct.h"
#include "sampling/fractal_pattern.h"

namespace hardline {
namespace {

// An affine colour image: each channel linear in x and y.
void affine(int x, int y, float out[3]) {
  out[0] = 0.1f + 0.01f * float(x) - 0.004f * float(y);
  out[1] = 0.5f - 0.002f * float(x) + 0.007f * float(y);
  out[2] = 0.25f + 0.003f * float(x) + 0.001f * float(y);
}

SampleSet sample_affine(int w, int h, const std::function<bool(int, int)>& traced) {
  SampleSet s(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (traced(x, y)) {
        float v[3];
        affine(x, y, v);
        s.set(x, y, v, SampleState::Traced);
      }
  return s;
}

double max_error(const ImageRGBf& img) {
  double e = 0.0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      float v[3];
      affine(x, y, v);
      for (int c = 0; c < 3; ++c) e = std::max(e, double(std::fabs(img.pixel(x, y)[c] - v[c])));
    }
  return e;
}

constexpr double kExact = 2e-5;  // float rounding only

TEST(FractalReconstruct, AffineImageIsExactFromTheBaseLatticeAlone) {
  for (auto [w, h] : {std::pair{64, 48}, std::pair{61, 37}, std::pair{9, 9}, std::pair{100, 13}}) {
    SampleSet s = sample_affine(w, h, [](int x, int y) { return pattern_level(x, y) == 0; });
    ImageRGBf out;
    const ReconstructStats st = reconstruct_fractal(s, out);
    EXPECT_LT(max_error(out), kExact) << w << "x" << h;
    EXPECT_EQ(st.base_missing, 0u);
  }
}

TEST(FractalReconstruct, AffineImageIsExactFromEveryPrefixOfTheLevels) {
  for (int last = 0; last < kPatternLevels; ++last) {
    SampleSet s = sample_affine(77, 53, [&](int x, int y) { return pattern_level(x, y) <= last; });
    ImageRGBf out;
    reconstruct_fractal(s, out);
    EXPECT_LT(max_error(out), kExact) << "levels 0.." << last;
  }
}

TEST(FractalReconstruct, AffineImageIsExactFromRandomSetsCutInsideALevel) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 20; ++trial) {
    const int w = 20 + int(rng() % 90), h = 20 + int(rng() % 70);
    const int level = int(rng() % 6);
    const double keep = std::uniform_real_distribution<double>(0.0, 1.0)(rng);
    std::vector<uint8_t> mask(size_t(w) * size_t(h));
    for (auto& m : mask) m = std::uniform_real_distribution<double>(0.0, 1.0)(rng) < keep;
    // All of level 0, any of the levels below `level`, part of `level`, and scattered finer
    // samples (features) anywhere.
    SampleSet s = sample_affine(w, h, [&](int x, int y) {
      const int l = pattern_level(x, y);
      const bool m = mask[size_t(y) * size_t(w) + size_t(x)];
      return l == 0 || l < level || (l == level && m) || (l > level && m && (x * 7 + y * 3) % 11 == 0);
    });
    ImageRGBf out;
    reconstruct_fractal(s, out);
    EXPECT_LT(max_error(out), kExact) << "trial " << trial << " " << w << "x" << h;
  }
}

TEST(FractalReconstruct, FullySampledSetReconstructsToItself) {
  std::mt19937 rng(7);
  SampleSet s(33, 29);
  for (int y = 0; y < 29; ++y)
    for (int x = 0; x < 33; ++x) {
      const float v[3] = {float(rng() % 1000) / 999.0f, float(rng() % 1000) / 999.0f, 0.5f};
      s.set(x, y, v, SampleState::Traced);
    }
  for (int x = 0; x < 33; x += 5) s.set(x, 3, s.values.pixel(x, 3), SampleState::Background);  // known too
  ImageRGBf out;
  const ReconstructStats st = reconstruct_fractal(s, out);
  EXPECT_TRUE(out.rgb == s.values.rgb);
  EXPECT_EQ(st.interpolated, 0u);
  // The rows a view's display transform sees are the samples too, each row once.
  std::vector<int> seen(29, 0);
  std::mutex m;
  reconstruct_fractal_rows(s, [&](int y, const float* row) {
    std::lock_guard<std::mutex> lock(m);
    ++seen[size_t(y)];
    EXPECT_EQ(std::memcmp(row, s.values.pixel(0, y), 33 * 3 * sizeof(float)), 0) << "row " << y;
  }, true);
  EXPECT_EQ(seen, std::vector<int>(29, 1));
}

TEST(FractalReconstruct, BackgroundPixelsAreKeptAndCountAsKnown) {
  SampleSet s = sample_affine(40, 40, [](int x, int y) { return pattern_level(x, y) == 0 && x < 20; });
  const float bg[3] = {0.9f, 0.1f, 0.1f};
  for (int y = 0; y < 40; ++y)
    for (int x = 20; x < 40; ++x) s.set(x, y, bg, SampleState::Background);
  ImageRGBf out;
  reconstruct_fractal(s, out);
  for (int y = 0; y < 40; ++y)
    for (int x = 20; x < 40; ++x) ASSERT_EQ(out.pixel(x, y)[0], 0.9f);
  float v[3];
  affine(3, 5, v);
  EXPECT_NEAR(out.pixel(3, 5)[0], v[0], kExact);
}

TEST(FractalReconstruct, TracedFinePixelSteersItsNeighbours) {
  // A black image with one bright traced level-3 pixel: the shapes it is a vertex of get
  // their other anchors filled from the coarser level, so its neighbours see it; a finest
  // (level-6) sample is a vertex of nothing and shows only in itself.
  SampleSet s(32, 32);
  const float zero[3] = {0, 0, 0}, one[3] = {1, 1, 1};
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      if (pattern_level(x, y) == 0) s.set(x, y, zero, SampleState::Traced);
  ASSERT_EQ(pattern_level(10, 10), 3);
  s.set(10, 10, one, SampleState::Traced);
  ASSERT_EQ(pattern_level(21, 20), 6);
  s.set(21, 20, one, SampleState::Traced);
  ImageRGBf out;
  const ReconstructStats st = reconstruct_fractal(s, out);
  EXPECT_GT(st.anchors_filled, 0u);
  EXPECT_EQ(out.pixel(10, 10)[0], 1.0f);
  for (auto [x, y] : {std::pair{11, 11}, std::pair{9, 10}, std::pair{10, 11}, std::pair{9, 9}})
    EXPECT_GT(out.pixel(x, y)[0], 0.1f) << x << "," << y;
  EXPECT_EQ(out.pixel(21, 20)[0], 1.0f);
  EXPECT_EQ(out.pixel(22, 20)[0], 0.0f);
  EXPECT_EQ(out.pixel(28, 28)[0], 0.0f);
}

// A frame that traced only the coarse part of its lattice (the queue traces it coarse to
// fine): the missing lattice points are bilinear inside the coarser squares, so x * y, which
// is bilinear, comes back exactly on the lattice from its 16-pixel part alone, and an affine
// image everywhere from the 16- and the 32-pixel parts.
TEST(FractalReconstruct, APartLatticeIsFilledBilinearlyFromItsCoarserPoints) {
  const int w = 65, h = 49;  // 16k + 1: the coarse lattices reach the last row and column
  SampleSet s(w, h);
  for (int y = 0; y < h; y += 16)
    for (int x = 0; x < w; x += 16) {
      const float v[3] = {float(x * y), float(x), float(y)};
      s.set(x, y, v, SampleState::Traced);
    }
  ImageRGBf out;
  const ReconstructStats st = reconstruct_fractal(s, out);
  EXPECT_EQ(st.base_missing, size_t(9 * 7 - 5 * 4));
  for (int y = 0; y < h; y += kPatternBase)
    for (int x = 0; x < w; x += kPatternBase) EXPECT_EQ(out.pixel(x, y)[0], float(x * y)) << x << "," << y;
  for (const auto& [size, spacing] : {std::pair{std::pair{65, 49}, 16}, {{65, 65}, 32}}) {
    const SampleSet part = sample_affine(size.first, size.second, [spacing](int x, int y) {
      return x % spacing == 0 && y % spacing == 0;
    });
    reconstruct_fractal(part, out);
    EXPECT_LT(max_error(out), kExact) << "from the " << spacing << "-pixel lattice";
  }
}

// The word-wise count of Traced states is std::count's, whatever the size and mix.
TEST(SampleSet, TracedCountIsTheNumberOfTracedStates) {
  std::mt19937 rng(5);
  for (const auto& [w, h] : {std::pair{1, 1}, {7, 3}, {64, 33}, {1024, 768}, {333, 17}}) {
    SampleSet s(w, h);
    for (auto& st : s.state) st = SampleState(rng() % 3);
    EXPECT_EQ(s.traced_count(), size_t(std::count(s.state.begin(), s.state.end(), SampleState::Traced))) << w << "x" << h;
  }
  SampleSet all(2049, 3);
  std::fill(all.state.begin(), all.state.end(), SampleState::Traced);
  EXPECT_EQ(all.traced_count(), all.state.size()) << "more than 255 ones in every byte lane";
}

TEST(FractalReconstruct, InvalidSetMissingBaseSamplesStillGivesAFrame) {
  SampleSet s = sample_affine(40, 30, [](int x, int y) { return pattern_level(x, y) == 0 && !(x == 16 && y == 8); });
  ImageRGBf out;
  const ReconstructStats st = reconstruct_fractal(s, out);
  EXPECT_EQ(st.base_missing, 1u);
  SampleSet empty(16, 16);
  const ReconstructStats st2 = reconstruct_fractal(empty, out);
  EXPECT_EQ(out.width, 16);
  EXPECT_GT(st2.base_missing, 0u);
  for (float v : out.rgb) EXPECT_TRUE(std::isfinite(v));
}

}  // namespace
}  // namespace hardline

// ---------------------------------------------------------------------------------------
// The straightforward implementation the optimised one replaced, kept as the
// reference: the optimised reconstruction must give the same bits and the same counts.
namespace hardline {
namespace reference {

namespace {

enum : uint8_t { kUnknown = 0, kKnown = 1, kNeeded = 2, kActivated = 4 };
constexpr int kMargin = kPatternBase;  // flags beyond the padded grid read as unknown

class PaddedGrid {
 public:
  PaddedGrid(ImageRGBf& out, int w, int h)
      : out_(out), w_(w), h_(h), wp_(padded(w)), hp_(padded(h)), stride_(wp_ + 2 * kMargin),
        flags_(size_t(stride_) * size_t(hp_ + 2 * kMargin), kUnknown),
        right_(size_t(wp_ - w_) * size_t(hp_) * 3, 0.0f), bottom_(size_t(w_) * size_t(hp_ - h_) * 3, 0.0f) {}

  // At least one whole level-0 square, so a 1-pixel frame still has a lattice.
  static int padded(int n) {
    return std::max(kPatternBase + 1, ((n - 1 + kPatternBase - 1) / kPatternBase) * kPatternBase + 1);
  }
  int wp() const { return wp_; }
  int hp() const { return hp_; }
  bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < wp_ && y < hp_; }
  bool in_frame(int x, int y) const { return x < w_ && y < h_; }
  // Valid for x, y within kMargin of the padded grid.
  uint8_t& flag(int x, int y) { return flags_[size_t(y + kMargin) * size_t(stride_) + size_t(x + kMargin)]; }
  bool known(int x, int y) { return flag(x, y) & kKnown; }
  void require(int x, int y) {
    if (!inside(x, y)) return;
    std::atomic_ref<uint8_t> f(flag(x, y));  // set from several threads; same bit, order-free
    if (!(f.load(std::memory_order_relaxed) & kKnown)) f.fetch_or(kNeeded, std::memory_order_relaxed);
  }
  float* value(int x, int y) {
    if (x < w_ && y < h_) return out_.pixel(x, y);
    if (x >= w_) return &right_[(size_t(y) * size_t(wp_ - w_) + size_t(x - w_)) * 3];
    return &bottom_[(size_t(y - h_) * size_t(w_) + size_t(x)) * 3];
  }

 private:
  ImageRGBf& out_;
  int w_, h_, wp_, hp_, stride_;
  std::vector<uint8_t> flags_;
  std::vector<float> right_, bottom_;
};

struct Anchors {
  int x[4], y[4];  // 0/2 and 1/3 are opposite pairs
};

inline int spacing_shift(int level) { return 3 - (level + 1) / 2; }  // spacing is 8, 4, 4, 2, 2, 1, 1
inline int spacing(int level) { return 1 << spacing_shift(level); }

// Diagonal anchors at odd levels (square centres), axial at even levels (diamond centres).
inline Anchors anchors_of(int x, int y, int level) {
  const int s = spacing(level);
  if (level & 1) return {{x - s, x + s, x + s, x - s}, {y - s, y - s, y + s, y + s}};
  return {{x - s, x, x + s, x}, {y, y - s, y, y + s}};
}

// Calls fn(x, y) for the points of `level` in rows [y0, y1) of the padded grid.
template <class Fn>
void for_rows_on_level(int level, int wp, int y0, int y1, Fn&& fn) {
  if (level == 0) {
    for (int y = (y0 + 7) / 8 * 8; y < y1; y += 8)
      for (int x = 0; x < wp; x += 8) fn(x, y);
    return;
  }
  const int k = spacing_shift(level), s = 1 << k;
  for (int y = y0; y < y1; ++y) {
    if (y & (s - 1)) continue;
    const bool odd_row = (y >> k) & 1;
    if (level & 1) {
      if (!odd_row) continue;
      for (int x = s; x < wp; x += 2 * s) fn(x, y);
    } else {
      for (int x = odd_row ? 0 : s; x < wp; x += 2 * s) fn(x, y);
    }
  }
}

template <class Fn>
void for_each_on_level_parallel(int level, int wp, int hp, Fn&& fn) {
  tbb::parallel_for(tbb::blocked_range<int>(0, hp, 16), [&](const tbb::blocked_range<int>& r) {
    for_rows_on_level(level, wp, r.begin(), r.end(), fn);
  });
}

// The centre pair of a level-L point: its two anchors of level L-1. At odd levels the
// point is (s(2i+1), s(2j+1)) and anchor 0 is (2si, 2sj), a level L-1 point iff i+j is odd;
// at even levels the pair runs across the point's odd coordinate.
inline int centre_pair(int x, int y, int level) {
  const int k = spacing_shift(level), s = 1 << k;
  if (level & 1) return ((((x - s) >> (k + 1)) + ((y - s) >> (k + 1))) & 1) ? 0 : 1;
  return ((x >> k) & 1) ? 1 : 0;
}

inline void mean2(float* out, const float* a, const float* b) {
  for (int c = 0; c < 3; ++c) out[c] = 0.5f * (a[c] + b[c]);
}

inline void mean4(float* out, const float* a, const float* b, const float* c, const float* d) {
  for (int k = 0; k < 3; ++k) out[k] = 0.25f * ((a[k] + c[k]) + (b[k] + d[k]));
}

// Shapes centred at level-`level` points get their anchors; so do their two parents.
void activate(PaddedGrid& g, int x, int y, int level) {
  if (level < 1 || !g.inside(x, y) || (g.flag(x, y) & kActivated)) return;
  g.flag(x, y) |= kActivated;
  const Anchors a = anchors_of(x, y, level);
  for (int i = 0; i < 4; ++i) g.require(a.x[i], a.y[i]);
  if (level >= 2) {
    const int p = centre_pair(x, y, level);
    activate(g, a.x[p], a.y[p], level - 1);
    activate(g, a.x[p + 2], a.y[p + 2], level - 1);
  }
}

}  // namespace

ReconstructStats reference_reconstruct(const SampleSet& samples, ImageRGBf& out) {
  ReconstructStats stats;
  const int w = samples.width(), h = samples.height();
  if (out.width != w || out.height != h) out = ImageRGBf(w, h);
  if (w <= 0 || h <= 0) return stats;
  PaddedGrid g(out, w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (samples.at(x, y) != SampleState::Missing) g.flag(x, y) = kKnown;

  // 1. Activation by traced points (levels 1..5; level 6 points are anchors of nothing).
  for (int level = 1; level < kPatternLevels - 1; ++level)
    for_rows_on_level(level, g.wp(), 0, h, [&](int x, int y) {
      if (x >= w || samples.at(x, y) != SampleState::Traced) return;
      const Anchors children = anchors_of(x, y, level + 1);  // child centres, by symmetry
      for (int i = 0; i < 4; ++i) activate(g, children.x[i], children.y[i], level + 1);
    });
  // 2. Needed points need their anchors, finest first.
  for (int level = kPatternLevels - 1; level >= 1; --level)
    for_each_on_level_parallel(level, g.wp(), g.hp(), [&](int x, int y) {
      if (!(g.flag(x, y) & kNeeded)) return;
      const Anchors a = anchors_of(x, y, level);
      for (int i = 0; i < 4; ++i) g.require(a.x[i], a.y[i]);
    });

  // 3a. Level 0: copy; missing in-frame anchors are filled coarse to fine by the pattern's
  //     rule on the lattice's own coordinates (i, j) = (x / 8, y / 8): the mean of the four
  //     anchors when the centre pair are samples, of the edge pair otherwise (or of the
  //     centre pair when the edge pair is not there); what has no anchors takes its known
  //     neighbours' mean; virtual anchors are extrapolated linearly (exact for affine).
  for (int y = 0; y < h; y += kPatternBase)
    for (int x = 0; x < w; x += kPatternBase) {
      if (samples.at(x, y) != SampleState::Missing) {
        const float* s = samples.values.pixel(x, y);
        float* d = g.value(x, y);
        d[0] = s[0]; d[1] = s[1]; d[2] = s[2];
      }
    }
  for (int level = 1; level < kPatternLevels; ++level)
    for (int y = 0; y < h; y += kPatternBase)
      for (int x = 0; x < w; x += kPatternBase) {
        const int i = x / kPatternBase, j = y / kPatternBase;
        if (pattern_level(i, j) != level || g.known(x, y)) continue;
        const Anchors a = anchors_of(i, j, level);
        bool in[4];
        for (int q = 0; q < 4; ++q)
          in[q] = a.x[q] >= 0 && a.y[q] >= 0 && a.x[q] * kPatternBase < w && a.y[q] * kPatternBase < h &&
                  g.known(a.x[q] * kPatternBase, a.y[q] * kPatternBase);
        auto v = [&](int q) { return g.value(a.x[q] * kPatternBase, a.y[q] * kPatternBase); };
        auto sample = [&](int q) {
          return samples.at(a.x[q] * kPatternBase, a.y[q] * kPatternBase) != SampleState::Missing;
        };
        const int c = centre_pair(i, j, level), e = c ^ 1;
        const bool centre = in[c] && in[c + 2], edge = in[e] && in[e + 2];
        if (centre && edge && sample(c) && sample(c + 2)) mean4(g.value(x, y), v(0), v(1), v(2), v(3));
        else if (edge) mean2(g.value(x, y), v(e), v(e + 2));
        else if (centre) mean2(g.value(x, y), v(c), v(c + 2));
        else continue;
        g.flag(x, y) |= kKnown;
        ++stats.base_missing;
      }
  for (int pass = 0; pass < 64; ++pass) {
    bool left = false, changed = false;
    for (int y = 0; y < h; y += kPatternBase)
      for (int x = 0; x < w; x += kPatternBase) {
        if (g.known(x, y)) continue;
        float sum[3] = {0, 0, 0};
        int n = 0;
        const int nx[4] = {x - 8, x + 8, x, x}, ny[4] = {y, y, y - 8, y + 8};
        for (int i = 0; i < 4; ++i)
          if (nx[i] >= 0 && ny[i] >= 0 && nx[i] < w && ny[i] < h && g.known(nx[i], ny[i])) {
            const float* v = g.value(nx[i], ny[i]);
            sum[0] += v[0]; sum[1] += v[1]; sum[2] += v[2];
            ++n;
          }
        if (n == 0) { left = true; continue; }
        float* d = g.value(x, y);
        for (int c = 0; c < 3; ++c) d[c] = sum[c] / float(n);
        g.flag(x, y) |= kKnown;
        ++stats.base_missing;
        changed = true;
      }
    if (!left) break;
    if (!changed || pass == 63) {  // nothing known on the base lattice: black, not a crash
      for (int y = 0; y < h; y += kPatternBase)
        for (int x = 0; x < w; x += kPatternBase)
          if (!g.known(x, y)) {
            float* d = g.value(x, y);
            d[0] = d[1] = d[2] = 0.0f;
            g.flag(x, y) |= kKnown;
            ++stats.base_missing;
          }
      break;
    }
  }
  auto extrapolate = [&](int x, int y, int dx, int dy) {
    float* d = g.value(x, y);
    const float* a = g.value(x - dx, y - dy);
    const bool two = x - 2 * dx >= 0 && y - 2 * dy >= 0;
    const float* b = two ? g.value(x - 2 * dx, y - 2 * dy) : a;
    for (int c = 0; c < 3; ++c) d[c] = two ? 2.0f * a[c] - b[c] : a[c];
    g.flag(x, y) |= kKnown;
  };
  const int xv = g.wp() - 1, yv = g.hp() - 1;
  if (xv >= w)
    for (int y = 0; y < h; y += kPatternBase) extrapolate(xv, y, kPatternBase, 0);
  if (yv >= h)
    for (int x = 0; x <= xv; x += kPatternBase) extrapolate(x, yv, 0, kPatternBase);

  // 3b. Levels 1..6, coarse to fine; points of one level are independent.
  std::atomic<size_t> filled{0}, interpolated{0};
  float* const frame_rgb = out.rgb.data();
  const SampleState* const state = samples.state.data();
  const float* const sample_rgb = samples.values.rgb.data();
  for (int level = 1; level < kPatternLevels; ++level) {
    const int s = spacing(level);
    // Anchor offsets in floats of `out` and in flags, for points whose anchors are all in the frame.
    const Anchors rel = anchors_of(0, 0, level);
    ptrdiff_t val_off[4], flag_off[4];
    for (int i = 0; i < 4; ++i) {
      val_off[i] = (ptrdiff_t(rel.y[i]) * w + rel.x[i]) * 3;
      flag_off[i] = &g.flag(rel.x[i] + kMargin, rel.y[i] + kMargin) - &g.flag(kMargin, kMargin);
    }
    tbb::parallel_for(tbb::blocked_range<int>(0, g.hp(), 16), [&](const tbb::blocked_range<int>& r) {
      size_t local_filled = 0, local_interp = 0;
      for_rows_on_level(level, g.wp(), r.begin(), r.end(), [&](int x, int y) {
        uint8_t& f = g.flag(x, y);
        const bool frame = g.in_frame(x, y);
        const size_t pix = size_t(y) * size_t(w) + size_t(x);
        if (frame && state[pix] != SampleState::Missing) {
          const float* src = sample_rgb + pix * 3;
          float* d = frame_rgb + pix * 3;
          d[0] = src[0]; d[1] = src[1]; d[2] = src[2];
          return;
        }
        const int c = level == 1 ? 0 : centre_pair(x, y, level);
        if (x >= s && y >= s && x + s < w && y + s < h) {  // fast path: every anchor in the frame
          float* d = frame_rgb + pix * 3;
          const bool all = level == 1 || (f & kNeeded) || (((&f)[flag_off[c]] & kKnown) && ((&f)[flag_off[c + 2]] & kKnown));
          if (all) {
            mean4(d, d + val_off[0], d + val_off[1], d + val_off[2], d + val_off[3]);
          } else {
            const int e = 1 - c;
            mean2(d, d + val_off[e], d + val_off[e + 2]);
          }
          if (f & kNeeded) {
            f = uint8_t((f | kKnown) & ~kNeeded);
            ++local_filled;
          } else {
            ++local_interp;
          }
          return;
        }
        const Anchors a = anchors_of(x, y, level);
        // On the padded grid's border one pair reaches outside: the other pair lies along
        // the border and gives the exact value for affine images on its own.
        const bool pair0 = g.inside(a.x[0], a.y[0]) && g.inside(a.x[2], a.y[2]);
        const bool pair1 = g.inside(a.x[1], a.y[1]) && g.inside(a.x[3], a.y[3]);
        const bool needed = f & kNeeded;
        const bool all = level == 1 || needed || (g.known(a.x[c], a.y[c]) && g.known(a.x[c + 2], a.y[c + 2]));
        // Without the centre pair, the edge pair: always inside, on a coarser shape's edge.
        const int e = all ? (pair0 ? 0 : 1) : 1 - c;
        if (all && pair0 && pair1)
          mean4(g.value(x, y), g.value(a.x[0], a.y[0]), g.value(a.x[1], a.y[1]), g.value(a.x[2], a.y[2]),
                g.value(a.x[3], a.y[3]));
        else
          mean2(g.value(x, y), g.value(a.x[e], a.y[e]), g.value(a.x[e + 2], a.y[e + 2]));
        if (needed) {
          f = uint8_t((f | kKnown) & ~kNeeded);
          if (frame) ++local_filled;
        } else if (frame) {
          ++local_interp;
        }
      });
      filled += local_filled;
      interpolated += local_interp;
    });
  }
  stats.anchors_filled = filled;
  stats.interpolated = interpolated + stats.anchors_filled;
  return stats;
}


}  // namespace reference

namespace {

SampleSet random_sample_set(std::mt19937& rng, int w, int h) {
  SampleSet s(w, h);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int mode = int(rng() % 5);
  const double base_keep = mode == 3 ? 0.9 : 1.0;  // mode 3: an invalid set, some level-0 pixels missing
  // Mode 4: the lattice traced coarse to fine, as the queue does, up to a step and part of it.
  const int base_upto = int(rng() % kPatternLevels);
  const double base_part = u(rng);
  const int upto = int(rng() % kPatternLevels);
  const double keep = u(rng), fine = 0.2 * u(rng), bg = mode == 2 ? 0.3 : 0.0;
  // Bands of fine samples, like features.
  const int bx = int(rng() % uint32_t(w)), by = int(rng() % uint32_t(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int l = pattern_level(x, y);
      bool on = l == 0 ? u(rng) < base_keep : (l < upto || (l == upto && u(rng) < keep) || u(rng) < fine);
      if (mode == 4 && l == 0) {
        const int step = pattern_level(x / kPatternBase, y / kPatternBase);
        on = step < base_upto || (step == base_upto && u(rng) < base_part);
      }
      if (mode == 1) on = on || (std::abs((x - bx) + (y - by)) < 3 && std::abs(x - bx) < w / 3);
      if (!on) continue;
      const float v[3] = {u(rng), u(rng), u(rng)};
      s.set(x, y, v, bg > 0.0 && x > bx && u(rng) < 0.9 ? SampleState::Background : SampleState::Traced);
    }
  return s;
}

void expect_same_as_reference(const SampleSet& s, const std::string& what) {
  ImageRGBf want, got;
  const ReconstructStats a = reference::reference_reconstruct(s, want);
  const ReconstructStats b = reconstruct_fractal(s, got);
  ASSERT_EQ(got.width, want.width) << what;
  ASSERT_EQ(got.height, want.height) << what;
  ASSERT_EQ(0, std::memcmp(got.rgb.data(), want.rgb.data(), want.rgb.size() * sizeof(float))) << what;
  EXPECT_EQ(a.interpolated, b.interpolated) << what;
  EXPECT_EQ(a.anchors_filled, b.anchors_filled) << what;
  EXPECT_EQ(a.base_missing, b.base_missing) << what;
}

TEST(FractalReconstruct, BitForBitTheSameAsTheReferenceOnRandomSets) {
  std::mt19937 rng(2024);
  for (int trial = 0; trial < 120; ++trial) {
    const int w = 1 + int(rng() % 150), h = 1 + int(rng() % 120);
    expect_same_as_reference(random_sample_set(rng, w, h), "trial " + std::to_string(trial) + " " +
                                                             std::to_string(w) + "x" + std::to_string(h));
  }
}

TEST(FractalReconstruct, BitForBitTheSameAsTheReferenceOnLargeFramesAndReusedWorkspace) {
  std::mt19937 rng(99);
  FractalReconstructor rec;
  for (auto [w, h] : {std::pair{1024, 768}, std::pair{333, 517}, std::pair{1024, 768}, std::pair{64, 1000}}) {
    const SampleSet s = random_sample_set(rng, w, h);
    ImageRGBf want, got, got2;
    const ReconstructStats a = reference::reference_reconstruct(s, want);
    const ReconstructStats b = rec.reconstruct(s, got);
    ASSERT_EQ(0, std::memcmp(got.rgb.data(), want.rgb.data(), want.rgb.size() * sizeof(float))) << w << "x" << h;
    EXPECT_EQ(a.interpolated, b.interpolated);
    EXPECT_EQ(a.anchors_filled, b.anchors_filled);
    EXPECT_EQ(a.base_missing, b.base_missing);
    for (int chunks : {1, 3, 7}) {  // the result does not depend on how the frame is split
      rec.set_max_chunks(chunks);
      rec.reconstruct(s, got2);
      ASSERT_TRUE(got2.rgb == got.rgb) << w << "x" << h << " chunks " << chunks;
    }
    rec.set_max_chunks(0);
  }
}

// What a finished-row hook was shown: how often each row (from several threads at a time),
// and a copy of its values; a row outside the frame fails the test. Rows never shown stay -1.
struct RowRecorder {
  int w, h;
  std::vector<std::atomic<int>> seen;
  std::vector<float> copy;
  RowRecorder(int width, int height)
      : w(width), h(height), seen(static_cast<size_t>(height)), copy(size_t(width) * size_t(height) * 3, -1.0f) {}
  FinishedRow hook() {
    return [this](int y, const float* rgb) {
      if (y < 0 || y >= h) {
        ADD_FAILURE() << "row " << y << " outside the frame";
        return;
      }
      seen[size_t(y)].fetch_add(1);
      std::memcpy(&copy[size_t(y) * size_t(w) * 3], rgb, size_t(w) * 3 * sizeof(float));
    };
  }
  void expect_each_row_once() const {
    for (int y = 0; y < h; ++y) ASSERT_EQ(seen[size_t(y)].load(), 1) << w << "x" << h << " row " << y;
  }
};

// The finished-row hook sees every row once, with the values the frame gets, whatever the
// split into strips (the display transform runs on it while the row is in cache).
TEST(FractalReconstruct, EachFinishedRowIsShownOnceWithTheFramesValues) {
  std::mt19937 rng(7);
  FractalReconstructor rec;
  for (auto [w, h] : {std::pair{1024, 768}, std::pair{333, 517}, std::pair{5, 3}}) {
    const SampleSet s = random_sample_set(rng, w, h);
    for (int chunks : {1, 3, 0}) {
      rec.set_max_chunks(chunks);
      RowRecorder rows(w, h);
      ImageRGBf got;
      rec.reconstruct(s, got, rows.hook());
      rows.expect_each_row_once();
      EXPECT_TRUE(rows.copy == got.rgb) << w << "x" << h << " chunks " << chunks;
    }
  }
}

// Rows only (a colour view writes no float frame): the same rows, each once.
TEST(FractalReconstruct, RowsOnlyShowTheSameRowsAsTheFrame) {
  std::mt19937 rng(11);
  FractalReconstructor rec;
  for (auto [w, h] : {std::pair{1024, 768}, std::pair{333, 517}, std::pair{5, 3}}) {
    const SampleSet s = random_sample_set(rng, w, h);
    ImageRGBf want;
    const ReconstructStats a = rec.reconstruct(s, want);
    for (int chunks : {1, 3, 0}) {
      rec.set_max_chunks(chunks);
      RowRecorder rows(w, h);
      const ReconstructStats b = rec.reconstruct_rows(s, rows.hook());
      rows.expect_each_row_once();
      EXPECT_TRUE(rows.copy == want.rgb) << w << "x" << h << " chunks " << chunks;
      EXPECT_EQ(b.interpolated, a.interpolated);
      EXPECT_EQ(b.anchors_filled, a.anchors_filled);
    }
    rec.set_max_chunks(0);
  }
  EXPECT_THROW(rec.reconstruct_rows(random_sample_set(rng, 8, 8), {}), std::invalid_argument);
}

// A frame of background with objects here and there (touching the frame's edges too, where
// the reads run on through the padding): inside them the lattice, random finer levels and
// bands, the rest missing; a few lone pixels in the background.
SampleSet objects_on_background(std::mt19937& rng, int w, int h, const float bg[3]) {
  SampleSet s(w, h);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  struct Disc { float x, y, r; };
  std::vector<Disc> discs;
  const int n = 1 + int(rng() % 4);
  for (int i = 0; i < n; ++i) {
    const bool at_edge = rng() % 2;
    discs.push_back({at_edge ? (rng() % 2 ? float(w - 1) : 0.0f) : u(rng) * float(w),
                     at_edge ? u(rng) * float(h) : (rng() % 3 ? u(rng) * float(h) : float(h - 1)),
                     2.0f + u(rng) * float(std::max(w, h)) / 5.0f});
  }
  const int upto = int(rng() % kPatternLevels);
  const double keep = u(rng), fine = 0.1 * u(rng);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      bool inside = u(rng) < 0.0005f;
      for (const Disc& d : discs) inside |= (float(x) - d.x) * (float(x) - d.x) + (float(y) - d.y) * (float(y) - d.y) < d.r * d.r;
      if (!inside) {
        s.set(x, y, bg, SampleState::Background);
        continue;
      }
      const int l = pattern_level(x, y);
      if (l == 0 || l < upto || (l == upto && u(rng) < keep) || u(rng) < fine) {
        const float v[3] = {u(rng), u(rng), u(rng)};
        s.set(x, y, v, SampleState::Traced);
      }
    }
  std::copy(bg, bg + 3, s.background);
  return s;
}

// Leaving the far background out of the sweep changes no pixel that is not background, for
// every split into strips; the rows still come once each.
TEST(FractalReconstruct, LeavingOutTheFarBackgroundChangesNoOtherPixel) {
  std::mt19937 rng(23);
  FractalReconstructor rec;
  const float bg[3] = {0.1f, 0.2f, 0.3f};
  for (auto [w, h] : {std::pair{1024, 768}, std::pair{333, 517}, std::pair{1002, 70}, std::pair{70, 1002},
                      std::pair{17, 9}, std::pair{5, 3}}) {
    for (int trial = 0; trial < 6; ++trial) {
      const SampleSet s = objects_on_background(rng, w, h, bg);
      ImageRGBf want;
      rec.set_max_chunks(0);
      rec.reconstruct(s, want);
      for (int chunks : {1, 3, 0}) {
        rec.set_max_chunks(chunks);
        RowRecorder rows(w, h);
        rec.reconstruct_rows(s, rows.hook(), true);
        rows.expect_each_row_once();
        size_t wrong = 0;
        for (size_t p = 0; p < s.state.size(); ++p)
          if (s.state[p] != SampleState::Background)
            wrong += std::memcmp(&rows.copy[p * 3], &want.rgb[p * 3], 3 * sizeof(float)) != 0;
        EXPECT_EQ(wrong, 0u) << w << "x" << h << " trial " << trial << " chunks " << chunks;
      }
    }
  }
}

}  // namespace
}  // namespace hardline
