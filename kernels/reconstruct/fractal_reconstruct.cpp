#include "reconstruct/fractal_reconstruct.h"

#include <emmintrin.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <functional>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include "sampling/fractal_pattern.h"

namespace hardline {

// How it works. The frame is padded to 8k+1 pixels a side so every level-0 square is whole;
// pixels beyond the frame are virtual (computed like the others, never written out).
// A point of level L >= 1 is the centre of a shape of the coarser pattern (a square at odd
// L, a diamond at even L) whose four anchors form two opposite pairs: the "centre pair",
// the two anchors of level L-1 (centres of the two coarser shapes that meet here), and the
// "edge pair", the other two (lying on the edge those coarser shapes share).
//  1. Every traced point activates the finer shapes it is an anchor of, and the coarser
//     shapes between them and the base square; their untraced anchors are "needed".
//  2. Needed anchors need their own anchors, down to level 0.
//  3. One coarse-to-fine sweep writes every pixel: traced and background ones are copied;
//     needed ones get the mean of their four anchors; every other untraced point gets the
//     mean of all four anchors when its centre pair is known samples (its own shape is
//     complete: the bilinear value at its centre), and the mean of its edge pair otherwise
//     (it lies on the edge of a coarser shape that was not refined: linear along that edge).
// Inside an unrefined square or diamond this reproduces bilinear (rotated bilinear)
// interpolation exactly, since bilinear values average to the centre value over either pair;
// every mean is over symmetric pairs, so affine images come out exact.
//
// How it is made fast (same arithmetic, same order, so the same bits as the plain version
// kept in tests/unit/reconstruct_test.cpp):
//  - Steps 1-2 touch only the points that matter: traced points of levels 1..5 are found
//    eight states at a time, activation and the needed closure run on worklists, and the
//    flags are stamped with a per-frame epoch so they never need clearing.
//  - Step 3 is one sweep down the frame in which level L works `kLag[L]` rows behind level
//    0, the least lag at which all its anchors are final. The live rows (16) sit in a small
//    ring that stays in cache; a finished row is copied out once. Virtual pixels live in
//    the ring like the others.
//  - Strips of rows are swept in parallel; each strip first sweeps the 16 rows above it
//    into its own ring, recomputing (identically) the anchors its first rows need.

namespace {

constexpr int kLag[kPatternLevels] = {0, 4, 8, 10, 12, 13, 14};
constexpr int kMaxLag = 14;
constexpr int kRingRows = 16;   // a power of two > kMaxLag + 1
constexpr int kWarmRows = 16;   // a multiple of 8, >= kMaxLag
constexpr int kMargin = kPatternBase;  // flag bytes beyond the padded grid: never set

inline int spacing_shift(int level) { return 3 - (level + 1) / 2; }  // spacing is 8, 4, 4, 2, 2, 1, 1

struct LevelTable {
  uint8_t v[64];
  LevelTable() {
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) v[y * 8 + x] = uint8_t(pattern_level(x, y));
  }
  int operator()(int x, int y) const { return v[(y & 7) * 8 + (x & 7)]; }
};
const LevelTable kLevelOf;

// Diagonal anchors at odd levels (square centres), axial at even levels (diamond centres);
// 0/2 and 1/3 are opposite pairs.
inline void anchors_of(int x, int y, int level, int ax[4], int ay[4]) {
  const int s = 1 << spacing_shift(level);
  if (level & 1) {
    ax[0] = x - s; ax[1] = x + s; ax[2] = x + s; ax[3] = x - s;
    ay[0] = y - s; ay[1] = y - s; ay[2] = y + s; ay[3] = y + s;
  } else {
    ax[0] = x - s; ax[1] = x; ax[2] = x + s; ax[3] = x;
    ay[0] = y; ay[1] = y - s; ay[2] = y; ay[3] = y + s;
  }
}

// The centre pair of a level-L point: its two anchors of level L-1. At odd levels the
// point is (s(2i+1), s(2j+1)) and anchor 0 is (2si, 2sj), a level L-1 point iff i+j is odd;
// at even levels the pair runs across the point's odd coordinate.
inline int centre_pair(int x, int y, int level) {
  const int k = spacing_shift(level), s = 1 << k;
  if (level & 1) return ((((x - s) >> (k + 1)) + ((y - s) >> (k + 1))) & 1) ? 0 : 1;
  return ((x >> k) & 1) ? 1 : 0;
}

inline bool on_level_row(int level, int r) {
  if (level == 0) return (r & 7) == 0;
  const int s = 1 << spacing_shift(level);
  return (level & 1) ? (r & (2 * s - 1)) == s : (r & (s - 1)) == 0;
}

// RGB means on 4-float loads (the ring rows are padded so the 4th float is readable);
// lane by lane the same IEEE operations as the scalar form 0.25f * ((a + c) + (b + d)).
inline __m128 load4(const float* p) { return _mm_loadu_ps(p); }
inline void store3(float* d, __m128 v) {
  _mm_storel_pi(reinterpret_cast<__m64*>(d), v);
  _mm_store_ss(d + 2, _mm_movehl_ps(v, v));
}
inline void mean4(float* d, const float* a0, const float* a1, const float* a2, const float* a3) {
  store3(d, _mm_mul_ps(_mm_set1_ps(0.25f),
                       _mm_add_ps(_mm_add_ps(load4(a0), load4(a2)), _mm_add_ps(load4(a1), load4(a3)))));
}
inline void mean2(float* d, const float* a, const float* b) {
  store3(d, _mm_mul_ps(_mm_set1_ps(0.5f), _mm_add_ps(load4(a), load4(b))));
}
inline void copy3(float* d, const float* s) { std::memcpy(d, s, 3 * sizeof(float)); }

// Per row phase (y & 7): 0x01 in the bytes of an 8-pixel word (x & 7 = byte) that are
// points of levels 1..5, the levels whose traced points activate finer shapes.
constexpr uint64_t kSourceBytes[8] = {0x0001000100010000ull, 0x0100010001000100ull, 0x0001000100010001ull,
                                      0x0100010001000100ull, 0x0001000100010001ull, 0x0100010001000100ull,
                                      0x0001000100010001ull, 0x0100010001000100ull};

}  // namespace

// Per-point bits of the flag grid (the padded grid and a margin, one byte per point).
enum : uint8_t {
  kStateBits = 3,    // the sample state: Traced 1, Background 2 (0 for virtual points)
  kBaseBit = 4,      // a level-0 point: never "needed" (its gaps are filled on its own lattice)
  kOutsideBit = 8,   // the margin beyond the padded grid
  kNeededBit = 16,   // an untraced anchor that finer samples need
  kActivatedBit = 32,
  kKnownBits = kStateBits | kNeededBit,  // known when its level is swept
};

struct FractalReconstructor::Impl {
  int w = -1, h = -1, wp = 0, hp = 0, fs = 0;
  std::vector<uint8_t> cell;
  std::array<std::vector<std::array<int, 2>>, kPatternLevels> needed;  // per level, in order of discovery
  size_t needed_in_frame = 0;
  int nbx = 0, nby = 0;  // the level-0 lattice, values and known flags
  std::vector<float> base;
  std::vector<uint8_t> base_known;
  size_t ring_stride = 0;  // floats per ring row
  std::vector<std::vector<float>> rings;
  int max_chunks = 0;
  // The frame in progress.
  const SampleState* state = nullptr;
  const float* svals = nullptr;
  float* outp = nullptr;

  static int padded(int n) {
    return std::max(kPatternBase + 1, ((n - 1 + kPatternBase - 1) / kPatternBase) * kPatternBase + 1);
  }
  size_t fi(int x, int y) const { return size_t(y + kMargin) * size_t(fs) + size_t(x + kMargin); }

  void resize(int width, int height) {
    if (width == w && height == h) return;
    w = width;
    h = height;
    wp = padded(w);
    hp = padded(h);
    fs = wp + 2 * kMargin;
    cell.assign(size_t(hp + 2 * kMargin) * size_t(fs), kOutsideBit);  // rows 0..hp-1 are rebuilt per frame
    nbx = (wp - 1) / kPatternBase + 1;
    nby = (hp - 1) / kPatternBase + 1;
    base.assign(size_t(nbx) * size_t(nby) * 3, 0.0f);
    base_known.assign(size_t(nbx) * size_t(nby), 0);
    ring_stride = (size_t(wp) * 3 + 4 + 15) & ~size_t(15);
    rings.clear();
  }

  // The flag grid's rows from the sample states; returns the number of samples.
  size_t build_cells() {
    const uint8_t* st = reinterpret_cast<const uint8_t*>(state);
    return tbb::parallel_reduce(
        tbb::blocked_range<int>(0, hp, 64), size_t(0),
        [&](const tbb::blocked_range<int>& rr, size_t n) {
          for (int y = rr.begin(); y < rr.end(); ++y) {
            uint8_t* row = &cell[fi(0, y)];
            if (y < h) {
              const uint8_t* src = st + size_t(y) * size_t(w);
              std::memcpy(row, src, size_t(w));
              std::memset(row + w, 0, size_t(wp - w));
              size_t k = 0;
              for (int x = 0; x < w; ++x) k += src[x] != 0;
              n += k;
            } else {
              std::memset(row, 0, size_t(wp));
            }
            if (y % kPatternBase == 0)
              for (int x = 0; x < wp; x += kPatternBase) row[x] |= kBaseBit;
          }
          return n;
        },
        std::plus<size_t>());
  }

  void require(int x, int y) {
    uint8_t& c = cell[fi(x, y)];
    if (c & (kStateBits | kBaseBit | kOutsideBit | kNeededBit)) return;
    c |= kNeededBit;
    needed[size_t(kLevelOf(x, y))].push_back({x, y});
    needed_in_frame += x < w && y < h;
  }

  // Shapes centred at level-`level` points get their anchors; so do their two parents.
  // (An activated level-1 shape has only level-0 anchors: nothing to do.)
  void activate(int x, int y, int level) {
    if (level < 2) return;
    uint8_t& c = cell[fi(x, y)];
    if (c & (kOutsideBit | kActivatedBit)) return;
    c |= kActivatedBit;
    int ax[4], ay[4];
    anchors_of(x, y, level, ax, ay);
    for (int i = 0; i < 4; ++i) require(ax[i], ay[i]);
    const int p = centre_pair(x, y, level);
    activate(ax[p], ay[p], level - 1);
    activate(ax[p + 2], ay[p + 2], level - 1);
  }

  // Steps 1 and 2: the needed bits of this frame.
  void mark() {
    for (auto& v : needed) v.clear();
    needed_in_frame = 0;
    const uint8_t* st = reinterpret_cast<const uint8_t*>(state);
    static_assert(uint8_t(SampleState::Traced) == 1 && uint8_t(SampleState::Background) == 2);
    auto source = [&](int x, int y) {
      const int level = kLevelOf(x, y);
      int cx[4], cy[4];
      anchors_of(x, y, level + 1, cx, cy);  // the centres of the finer shapes, by symmetry
      for (int i = 0; i < 4; ++i) activate(cx[i], cy[i], level + 1);
    };
    for (int y = 0; y < h; ++y) {
      const uint8_t* row = st + size_t(y) * size_t(w);
      const uint64_t pos = kSourceBytes[y & 7];
      int x0 = 0;
      for (; x0 + 8 <= w; x0 += 8) {
        uint64_t v;
        std::memcpy(&v, row + x0, 8);
        for (uint64_t m = v & pos; m; m &= m - 1) source(x0 + (__builtin_ctzll(m) >> 3), y);
      }
      for (int x = x0; x < w; ++x)
        if (((pos >> (8 * (x & 7))) & 1) && row[x] == uint8_t(SampleState::Traced)) source(x, y);
    }
    for (int level = kPatternLevels - 2; level >= 2; --level)
      for (size_t i = 0; i < needed[size_t(level)].size(); ++i) {
        const auto [x, y] = needed[size_t(level)][i];
        int ax[4], ay[4];
        anchors_of(x, y, level, ax, ay);
        for (int j = 0; j < 4; ++j) require(ax[j], ay[j]);
      }
  }

  // Level 0 on its own lattice: copy; a missing in-frame anchor (an invalid set) takes its
  // known neighbours' mean; virtual anchors are extrapolated linearly (exact for affine).
  // Returns {missing, samples} on the in-frame lattice.
  std::array<size_t, 2> fill_base() {
    size_t missing = 0, samples = 0;
    const int fx = (w - 1) / kPatternBase + 1, fy = (h - 1) / kPatternBase + 1;  // in-frame lattice
    auto val = [&](int i, int j) { return &base[(size_t(j) * size_t(nbx) + size_t(i)) * 3]; };
    auto known = [&](int i, int j) -> uint8_t& { return base_known[size_t(j) * size_t(nbx) + size_t(i)]; };
    std::fill(base_known.begin(), base_known.end(), 0);
    for (int j = 0; j < fy; ++j)
      for (int i = 0; i < fx; ++i) {
        const size_t p = size_t(j) * kPatternBase * size_t(w) + size_t(i) * kPatternBase;
        if (state[p] != SampleState::Missing) {
          copy3(val(i, j), svals + p * 3);
          known(i, j) = 1;
          ++samples;
        }
      }
    for (int pass = 0; pass < 64 && samples < size_t(fx) * size_t(fy); ++pass) {
      bool left = false, changed = false;
      for (int j = 0; j < fy; ++j)
        for (int i = 0; i < fx; ++i) {
          if (known(i, j)) continue;
          float sum[3] = {0, 0, 0};
          int n = 0;
          const int ni[4] = {i - 1, i + 1, i, i}, nj[4] = {j, j, j - 1, j + 1};
          for (int q = 0; q < 4; ++q)
            if (ni[q] >= 0 && nj[q] >= 0 && ni[q] < fx && nj[q] < fy && known(ni[q], nj[q])) {
              const float* v = val(ni[q], nj[q]);
              sum[0] += v[0]; sum[1] += v[1]; sum[2] += v[2];
              ++n;
            }
          if (n == 0) { left = true; continue; }
          float* d = val(i, j);
          for (int c = 0; c < 3; ++c) d[c] = sum[c] / float(n);
          known(i, j) = 1;
          ++missing;
          changed = true;
        }
      if (!left) break;
      if (!changed || pass == 63) {  // nothing known on the base lattice: black, not a crash
        for (int j = 0; j < fy; ++j)
          for (int i = 0; i < fx; ++i)
            if (!known(i, j)) {
              float* d = val(i, j);
              d[0] = d[1] = d[2] = 0.0f;
              known(i, j) = 1;
              ++missing;
            }
        break;
      }
    }
    auto extrapolate = [&](int i, int j, int di, int dj) {
      float* d = val(i, j);
      const float* a = val(i - di, j - dj);
      const bool two = i - 2 * di >= 0 && j - 2 * dj >= 0;
      const float* b = two ? val(i - 2 * di, j - 2 * dj) : a;
      for (int c = 0; c < 3; ++c) d[c] = two ? 2.0f * a[c] - b[c] : a[c];
    };
    if (wp - 1 >= w)
      for (int j = 0; j < fy; ++j) extrapolate(nbx - 1, j, 1, 0);
    if (hp - 1 >= h)
      for (int i = 0; i < nbx; ++i) extrapolate(i, nby - 1, 0, 1);
    return {missing, samples};
  }

  // The points of level `level` in row r of the ring.
  void level_row(int level, int r, float* ring) const {
    const int k = spacing_shift(level), s = 1 << k, step = 2 * s;
    const size_t rs = ring_stride;
    float* const mid = ring + size_t(r & (kRingRows - 1)) * rs;
    const bool has_up = r - s >= 0, has_dn = r + s < hp;
    const float* const up = ring + size_t((r - s) & (kRingRows - 1)) * rs;  // read only when has_up
    const float* const dn = ring + size_t((r + s) & (kRingRows - 1)) * rs;
    const uint8_t* const cm = &cell[fi(0, r)];
    const uint8_t* const cu = &cell[fi(0, r - s)];  // margin rows when outside
    const uint8_t* const cd = &cell[fi(0, r + s)];
    const float* const vmid = svals + (r < h ? size_t(r) * size_t(w) * 3 : 0);  // read only for samples
    if (level & 1) {
      const int J = (r - s) >> (k + 1);
      for (int x = s, i = 0; x < wp; x += step, ++i) {
        float* d = mid + size_t(x) * 3;
        const uint8_t c = cm[x];
        if (c & kStateBits) {
          copy3(d, vmid + size_t(x) * 3);
          continue;
        }
        const float* a0 = up + size_t(x - s) * 3;
        const float* a1 = up + size_t(x + s) * 3;
        const float* a2 = dn + size_t(x + s) * 3;
        const float* a3 = dn + size_t(x - s) * 3;
        if (level == 1 || (c & kNeededBit)) {
          mean4(d, a0, a1, a2, a3);
        } else if ((i + J) & 1) {  // centre pair 0: anchors 0 and 2
          if ((cu[x - s] & kKnownBits) && (cd[x + s] & kKnownBits))
            mean4(d, a0, a1, a2, a3);
          else
            mean2(d, a1, a3);
        } else {  // centre pair 1: anchors 1 and 3
          if ((cu[x + s] & kKnownBits) && (cd[x - s] & kKnownBits))
            mean4(d, a0, a1, a2, a3);
          else
            mean2(d, a0, a2);
        }
      }
    } else if (((r >> k) & 1) == 0) {
      // On a row of the coarser lattice: the centre pair is vertical, the edge pair horizontal.
      const bool inner = has_up && has_dn;
      for (int x = s; x < wp; x += step) {
        float* d = mid + size_t(x) * 3;
        const uint8_t c = cm[x];
        if (c & kStateBits) {
          copy3(d, vmid + size_t(x) * 3);
          continue;
        }
        if (inner && ((c & kNeededBit) || ((cu[x] & kKnownBits) && (cd[x] & kKnownBits))))
          mean4(d, d - 3 * s, up + size_t(x) * 3, d + 3 * s, dn + size_t(x) * 3);
        else  // inside a coarser edge, or on the grid's top or bottom border
          mean2(d, d - 3 * s, d + 3 * s);
      }
    } else {
      // Between rows of the coarser lattice: the centre pair is horizontal.
      for (int x = 0; x < wp; x += step) {
        float* d = mid + size_t(x) * 3;
        const uint8_t c = cm[x];
        if (c & kStateBits) {
          copy3(d, vmid + size_t(x) * 3);
          continue;
        }
        const float* a1 = up + size_t(x) * 3;
        const float* a3 = dn + size_t(x) * 3;
        if (x > 0 && x < wp - 1 && ((c & kNeededBit) || ((cm[x - s] & kKnownBits) && (cm[x + s] & kKnownBits))))
          mean4(d, d - 3 * s, a1, d + 3 * s, a3);
        else  // inside a coarser edge, or on the grid's left or right border
          mean2(d, a1, a3);
      }
    }
  }

  // A finished row to the output, with streaming stores (the frame is written once and
  // not read back here: no need to pull it into the cache first).
  static void emit(float* dst, const float* src, size_t n) {
    size_t i = 0;
    for (; i < n && (reinterpret_cast<uintptr_t>(dst + i) & 15); ++i) dst[i] = src[i];
    for (; i + 4 <= n; i += 4) _mm_stream_ps(dst + i, _mm_loadu_ps(src + i));
    for (; i < n; ++i) dst[i] = src[i];
  }

  // Step 3 for frame rows [y0, y1) (y0 a multiple of 8), written to the output.
  void sweep(int y0, int y1, float* ring) const {
    const int ys = y0 >= kWarmRows ? y0 - kWarmRows : 0;
    const bool cold = ys == 0;  // nothing above: every row is valid from the start
    const int ylast = std::min(y1 - 1, hp - 1) + kMaxLag;
    const size_t row_floats = size_t(w) * 3;
    for (int Y = ys; Y <= ylast; ++Y) {
      for (int level = 0; level < kPatternLevels; ++level) {
        const int r = Y - kLag[level];
        // Rows of a warm start whose anchors lie above the start are skipped.
        if (r < 0 || r >= hp || r < ys + (cold ? 0 : kLag[level]) || !on_level_row(level, r)) continue;
        if (level == 0) {
          float* row = ring + size_t(r & (kRingRows - 1)) * ring_stride;
          const float* b = &base[size_t(r / kPatternBase) * size_t(nbx) * 3];
          for (int i = 0; i < nbx; ++i) copy3(row + size_t(i) * kPatternBase * 3, b + size_t(i) * 3);
        } else {
          level_row(level, r, ring);
        }
      }
      const int e = Y - kMaxLag;
      if (e >= y0 && e < y1)
        emit(outp + size_t(e) * row_floats, ring + size_t(e & (kRingRows - 1)) * ring_stride, row_floats);
    }
    _mm_sfence();
  }
};

FractalReconstructor::FractalReconstructor() : impl_(std::make_unique<Impl>()) {}
FractalReconstructor::~FractalReconstructor() = default;
FractalReconstructor::FractalReconstructor(FractalReconstructor&&) noexcept = default;
FractalReconstructor& FractalReconstructor::operator=(FractalReconstructor&&) noexcept = default;

void FractalReconstructor::set_max_chunks(int n) { impl_->max_chunks = std::max(0, n); }

ReconstructStats FractalReconstructor::reconstruct(const SampleSet& samples, ImageRGBf& out) {
  ReconstructStats stats;
  const int w = samples.width(), h = samples.height();
  if (out.width != w || out.height != h) out = ImageRGBf(w, h);
  if (w <= 0 || h <= 0) return stats;
  Impl& m = *impl_;
  m.resize(w, h);
  m.state = samples.state.data();
  m.svals = samples.values.rgb.data();
  m.outp = out.rgb.data();

  const size_t samples_total = m.build_cells();
  m.mark();
  const auto [missing, base_samples] = m.fill_base();
  stats.base_missing = missing;
  stats.anchors_filled = m.needed_in_frame;
  // Every in-frame pixel above level 0 that is not a sample gets a value.
  const size_t base_in_frame = size_t((w - 1) / kPatternBase + 1) * size_t((h - 1) / kPatternBase + 1);
  stats.interpolated = size_t(w) * size_t(h) - base_in_frame - (samples_total - base_samples);

  // Strips of rows, a multiple of 8 each, swept in parallel.
  const int want = m.max_chunks > 0 ? m.max_chunks : 2 * tbb::this_task_arena::max_concurrency();
  const int strips_max = std::max(1, std::min(want, (h + 63) / 64));
  const int rows = ((h + strips_max - 1) / strips_max + kPatternBase - 1) / kPatternBase * kPatternBase;
  const int strips = (h + rows - 1) / rows;
  if (int(m.rings.size()) < strips) m.rings.resize(size_t(strips));
  tbb::parallel_for(0, strips, [&](int c) {
    std::vector<float>& ring = m.rings[size_t(c)];
    if (ring.size() != m.ring_stride * kRingRows) ring.assign(m.ring_stride * kRingRows, 0.0f);
    m.sweep(c * rows, std::min(h, (c + 1) * rows), ring.data());
  });
  return stats;
}

ReconstructStats reconstruct_fractal(const SampleSet& samples, ImageRGBf& out) {
  // One workspace per thread; a nested call on the same thread (a task stolen while this
  // one waits inside parallel_for) gets a workspace of its own.
  thread_local FractalReconstructor workspace;
  thread_local bool busy = false;
  if (busy) {
    FractalReconstructor local;
    return local.reconstruct(samples, out);
  }
  busy = true;
  struct Release {
    ~Release() { busy = false; }
  } release;
  return workspace.reconstruct(samples, out);
}

}  // namespace hardline
