#include "reconstruct/fractal_reconstruct.h"

#include <emmintrin.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <functional>
#include <stdexcept>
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
// Activation climbs at most 1+1+2+2+4 rows from a source's child and the needed closure
// 1+2+2+4+4 more: every byte the marking of one source reads or writes lies within 24 rows.
constexpr int kMarkReach = 24;
constexpr int kMarkRows = 64;  // rows per marking strip: > 2 * kMarkReach
static_assert(kMarkRows > 2 * kMarkReach);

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
inline uint64_t load8(const uint8_t* p) {
  uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}
constexpr uint64_t rep8(uint8_t b) { return 0x0101010101010101ull * b; }
constexpr uint64_t kEvenBytes = 0x00FF00FF00FF00FFull;  // bytes 0, 2, 4, 6 of a little-endian word
constexpr uint64_t kOddBytes = 0xFF00FF00FF00FF00ull;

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
  std::array<std::array<ptrdiff_t, 4>, kPatternLevels> anchor_offset{};  // per level, in cell bytes
  // The marking's worklists, one set per row strip marked in parallel.
  struct MarkStrip {
    std::array<std::vector<std::array<int, 2>>, kPatternLevels> needed;  // per level, in order of discovery
    size_t in_frame = 0;
  };
  std::vector<MarkStrip> mark_strips;
  std::vector<uint8_t> dense;  // per spacing-4 lattice point: see mark()
  int dense_w = 0;
  size_t needed_in_frame = 0;
  int nbx = 0, nby = 0;  // the level-0 lattice, values and known flags
  std::vector<float> base;
  std::vector<uint8_t> base_known;
  size_t ring_stride = 0;  // floats per ring row
  std::vector<std::vector<float>> rings;
  int max_chunks = 0;
  // Background left out (reconstruct_rows' skip_background): per in-frame row its first and
  // last pixel that is not background, and per 8-row band the columns [first, last] to sweep
  // (first > last: none), every point that a non-background point reads, directly or through
  // the points it reads, with room to spare (kSkipReach).
  bool skip_background = false;
  std::vector<std::array<int, 2>> row_extent;
  std::vector<std::array<int, 2>> band_columns;
  // A non-background point reads points at most 4 pixels away; those that are not background
  // are non-background points themselves, but for the virtual ones beyond the frame's right
  // and bottom edges, through which reads run on along the padding: at most 4 + 2 + 1 pixels
  // more. So 16 pixels (and rows) around every non-background pixel cover all it depends on.
  static constexpr int kSkipReach = 16;
  // The frame in progress.
  const SampleState* state = nullptr;
  const float* svals = nullptr;
  float* outp = nullptr;  // the frame (null: rows only go to on_row)

  static int padded(int n) {
    return std::max(kPatternBase + 1, ((n - 1 + kPatternBase - 1) / kPatternBase) * kPatternBase + 1);
  }
  size_t fi(int x, int y) const { return size_t(y + kMargin) * size_t(fs) + size_t(x + kMargin); }
  // The frame pixel of in-frame base-lattice point (i, j).
  size_t lattice_pixel(int i, int j) const { return size_t(j) * kPatternBase * size_t(w) + size_t(i) * kPatternBase; }

  void resize(int width, int height) {
    if (width == w && height == h) return;
    w = width;
    h = height;
    wp = padded(w);
    hp = padded(h);
    fs = wp + 2 * kMargin;
    cell.assign(size_t(hp + 2 * kMargin) * size_t(fs), kOutsideBit);  // rows 0..hp-1 are rebuilt per frame
    for (int level = 1; level < kPatternLevels; ++level) {
      int ax[4], ay[4];
      anchors_of(0, 0, level, ax, ay);
      for (int j = 0; j < 4; ++j) anchor_offset[size_t(level)][size_t(j)] = ptrdiff_t(ay[j]) * fs + ax[j];
    }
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
              if (skip_background) row_extent[size_t(y)] = non_background_extent(src);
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

  // The first and last pixel of a row of states that is not Background ({w, -1}: none).
  std::array<int, 2> non_background_extent(const uint8_t* src) const {
    constexpr uint8_t kBg = uint8_t(SampleState::Background);
    int first = 0, last = w - 1;
    while (first + 8 <= w && load8(src + first) == rep8(kBg)) first += 8;
    while (first < w && src[first] == kBg) ++first;
    if (first == w) return {w, -1};
    while (last - 7 > first && load8(src + last - 7) == rep8(kBg)) last -= 8;
    while (src[last] == kBg) --last;
    return {first, last};
  }

  // band_columns from row_extent: each band's rows and those of the two bands either side
  // (kSkipReach rows), widened by kSkipReach pixels and out to multiples of 8.
  void plan_background_skip() {
    const int bands = (hp - 1) / kPatternBase + 1;
    std::vector<std::array<int, 2>> core(size_t(bands), {w, -1});
    for (int y = 0; y < h; ++y) {
      std::array<int, 2>& c = core[size_t(y / kPatternBase)];
      c[0] = std::min(c[0], row_extent[size_t(y)][0]);
      c[1] = std::max(c[1], row_extent[size_t(y)][1]);
    }
    static_assert(kSkipReach <= 2 * kPatternBase);
    band_columns.assign(size_t(bands), {1, 0});
    for (int b = 0; b < bands; ++b) {
      int first = w, last = -1;
      for (int n = std::max(0, b - 2); n <= std::min(bands - 1, b + 2); ++n) {
        first = std::min(first, core[size_t(n)][0]);
        last = std::max(last, core[size_t(n)][1]);
      }
      if (first > last) continue;
      band_columns[size_t(b)] = {std::max(0, first - kSkipReach) / kPatternBase * kPatternBase,
                                 std::min(wp - 1, (last + kSkipReach + kPatternBase - 1) / kPatternBase * kPatternBase)};
    }
  }

  void require(MarkStrip& m, int x, int y) {
    uint8_t& c = cell[fi(x, y)];
    if (c & (kStateBits | kBaseBit | kOutsideBit | kNeededBit)) return;
    c |= kNeededBit;
    m.needed[size_t(kLevelOf(x, y))].push_back({x, y});
    m.in_frame += x < w && y < h;
  }

  // Shapes centred at level-`level` points get their anchors; so do their two parents.
  // (An activated level-1 shape has only level-0 anchors: nothing to do.)
  // Every traced point of levels 2..5 ends up activated (as a parent of the finer shapes
  // it activates), so mark_rows activates those directly; then a shape whose anchors are
  // all samples (nothing to require) and whose centre pair is traced (activated anyway) or
  // of level 1 has no effect, and is skipped. That makes densely traced levels cheap.
  // True when activating the level-`level` point at cell index i would change nothing.
  bool inactive(size_t i, int x, int y, int level) const {
    const uint8_t c = cell[i];
    if (c & (kOutsideBit | kActivatedBit)) return true;
    constexpr uint8_t kInert = kStateBits | kBaseBit | kOutsideBit;  // require() does nothing
    const ptrdiff_t* off = anchor_offset[size_t(level)].data();
    const uint8_t b0 = cell[size_t(ptrdiff_t(i) + off[0])], b1 = cell[size_t(ptrdiff_t(i) + off[1])];
    const uint8_t b2 = cell[size_t(ptrdiff_t(i) + off[2])], b3 = cell[size_t(ptrdiff_t(i) + off[3])];
    if (!((b0 & kInert) && (b1 & kInert) && (b2 & kInert) && (b3 & kInert))) return false;
    if (level == 2) return true;
    constexpr uint8_t kTraced = uint8_t(SampleState::Traced);
    const int p = centre_pair(x, y, level);
    return ((p ? b1 : b0) & (kStateBits | kOutsideBit)) == kTraced &&
           ((p ? b3 : b2) & (kStateBits | kOutsideBit)) == kTraced;
  }

  void activate(MarkStrip& m, int x, int y, int level) {
    if (level < 2) return;
    const size_t i = fi(x, y);
    if (inactive(i, x, y, level)) return;
    activate_at(m, i, x, y, level);
  }

  [[gnu::noinline]] void activate_at(MarkStrip& m, size_t i, int x, int y, int level) {
    uint8_t& c = cell[i];
    const int p = centre_pair(x, y, level);
    c |= kActivatedBit;
    int ax[4], ay[4];
    anchors_of(x, y, level, ax, ay);
    for (int j = 0; j < 4; ++j) require(m, ax[j], ay[j]);
    activate(m, ax[p], ay[p], level - 1);
    activate(m, ax[p + 2], ay[p + 2], level - 1);
  }

  // Steps 1 and 2 for the sources in rows [y0, y1): the needed bits they cause. Activation
  // and the needed closure reach less than kMarkReach rows from a source, so strips two
  // apart never touch the same bytes.
  void mark_rows(MarkStrip& m, int y0, int y1) {
    for (auto& v : m.needed) v.clear();
    m.in_frame = 0;
    const uint8_t* st = reinterpret_cast<const uint8_t*>(state);
    static_assert(uint8_t(SampleState::Traced) == 1 && uint8_t(SampleState::Background) == 2);
    // Every traced point of levels 2..5 ends up activated (as a parent of the finer shapes
    // it activates), so it is activated directly; a finer shape whose anchors are all
    // samples and whose centre pair is traced (or of level 1) then has nothing left to do:
    // its anchors need nothing and its parents are activated anyway. Skipping those is
    // what makes densely traced levels cheap.
    auto source = [&](int x, int y) {
      const int level = kLevelOf(x, y);
      if (level <= 2 && dense[size_t(y / 4) * size_t(dense_w) + size_t(x / 4)]) return;
      const size_t q = fi(x, y);
      if (level >= 2 && !inactive(q, x, y, level)) activate_at(m, q, x, y, level);
      const int cl = level + 1;
      const ptrdiff_t* off = anchor_offset[size_t(cl)].data();  // the centres of the finer shapes, by symmetry
      int cx[4], cy[4];
      anchors_of(x, y, cl, cx, cy);
      for (int i = 0; i < 4; ++i) {
        const size_t d = size_t(ptrdiff_t(q) + off[i]);
        if (!inactive(d, cx[i], cy[i], cl)) activate_at(m, d, cx[i], cy[i], cl);
      }
    };
    for (int y = y0; y < y1; ++y) {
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
      for (size_t i = 0; i < m.needed[size_t(level)].size(); ++i) {
        const auto [x, y] = m.needed[size_t(level)][i];
        int ax[4], ay[4];
        anchors_of(x, y, level, ax, ay);
        for (int j = 0; j < 4; ++j) require(m, ax[j], ay[j]);
      }
  }

  // Steps 1 and 2. Every needed point is processed once, by the strip that marked it; the
  // closure is a fixpoint, so the order (and the strips) do not change the result.
  void mark() {
    // A traced point of level 1 or 2 whose 5x5 neighbourhood on the spacing-4 lattice
    // (levels 0..2) is all traced, in the frame, does nothing: every shape it could
    // activate has traced anchors and a traced centre pair. Found per lattice point once.
    dense_w = (w - 1) / 4 + 1;
    const int dh = (h - 1) / 4 + 1;
    dense.assign(size_t(dense_w) * size_t(dh), 0);
    std::vector<uint8_t> across(dense.size());
    for (int j = 0; j < dh; ++j) {
      const SampleState* row = state + size_t(j) * 4 * size_t(w);
      int run = 0;  // traced lattice points ending at i
      std::vector<int> runs(static_cast<size_t>(dense_w));
      for (int i = 0; i < dense_w; ++i) runs[size_t(i)] = run = row[size_t(i) * 4] == SampleState::Traced ? run + 1 : 0;
      for (int i = 0; i + 2 < dense_w; ++i) across[size_t(j) * size_t(dense_w) + size_t(i)] = i >= 2 && runs[size_t(i + 2)] >= 5;
    }
    for (int j = 2; j + 2 < dh; ++j)
      for (int i = 0; i < dense_w; ++i) {
        uint8_t all = 1;
        for (int dj = -2; dj <= 2; ++dj) all &= across[size_t(j + dj) * size_t(dense_w) + size_t(i)];
        dense[size_t(j) * size_t(dense_w) + size_t(i)] = all;
      }
    const int strips = (h + kMarkRows - 1) / kMarkRows;
    if (int(mark_strips.size()) < strips) mark_strips.resize(size_t(strips));
    for (int parity = 0; parity < 2; ++parity)
      tbb::parallel_for(0, (strips - parity + 1) / 2, [&](int i) {
        const int k = 2 * i + parity;
        mark_rows(mark_strips[size_t(k)], k * kMarkRows, std::min(h, (k + 1) * kMarkRows));
      });
    needed_in_frame = 0;
    for (int k = 0; k < strips; ++k) needed_in_frame += mark_strips[size_t(k)].in_frame;
  }

  // Level 0 on its own lattice: copy; missing in-frame anchors (a frame that traced only part
  // of its lattice) are filled by the pattern's rule one period up, coarse to fine, as the
  // queue traces them (sampling/ray_queue.h): a missing point takes the mean of its four
  // anchors on the lattice when its centre pair are samples, of its edge pair otherwise
  // (bilinear inside the coarser shapes that were traced); what that leaves (no anchors)
  // takes its known neighbours' mean. Virtual anchors are extrapolated linearly (exact for
  // affine). Returns {missing, samples} on the in-frame lattice.
  std::array<size_t, 2> fill_base() {
    size_t missing = 0, samples = 0;
    const int fx = (w - 1) / kPatternBase + 1, fy = (h - 1) / kPatternBase + 1;  // in-frame lattice
    auto val = [&](int i, int j) { return &base[(size_t(j) * size_t(nbx) + size_t(i)) * 3]; };
    auto known = [&](int i, int j) -> uint8_t& { return base_known[size_t(j) * size_t(nbx) + size_t(i)]; };
    std::fill(base_known.begin(), base_known.end(), 0);
    for (int j = 0; j < fy; ++j)
      for (int i = 0; i < fx; ++i) {
        const size_t p = lattice_pixel(i, j);
        if (state[p] != SampleState::Missing) {
          copy3(val(i, j), svals + p * 3);
          known(i, j) = 1;
          ++samples;
        }
      }
    if (samples < size_t(fx) * size_t(fy)) missing += fill_base_by_pattern(fx, fy);
    for (int pass = 0; pass < 64 && samples + missing < size_t(fx) * size_t(fy); ++pass) {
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

  // The pattern's rule on the in-frame base lattice (fill_base), levels 1..6 of the lattice's
  // own coordinates; returns the points filled.
  size_t fill_base_by_pattern(int fx, int fy) {
    auto at = [&](int i, int j) { return size_t(j) * size_t(nbx) + size_t(i); };
    auto sample = [&](int i, int j) { return state[lattice_pixel(i, j)] != SampleState::Missing; };
    size_t filled = 0;
    for (int level = 1; level < kPatternLevels; ++level) {
      const int k = spacing_shift(level), sp = 1 << k;
      for (int j = (level & 1) ? sp : 0; j < fy; j += (level & 1) ? 2 * sp : sp)  // the level's rows ...
        for (int i = ((level & 1) || !((j >> k) & 1)) ? sp : 0; i < fx; i += 2 * sp) {  // ... and points
          if (base_known[at(i, j)]) continue;
          int ax[4], ay[4];
          anchors_of(i, j, level, ax, ay);
          bool in[4];
          for (int q = 0; q < 4; ++q)
            in[q] = ax[q] >= 0 && ay[q] >= 0 && ax[q] < fx && ay[q] < fy && base_known[at(ax[q], ay[q])];
          const int c = centre_pair(i, j, level), e = c ^ 1;
          const bool centre = in[c] && in[c + 2], edge = in[e] && in[e + 2];
          float* d = &base[at(i, j) * 3];
          auto v = [&](int q) { return &base[at(ax[q], ay[q]) * 3]; };
          if (centre && edge && sample(ax[c], ay[c]) && sample(ax[c + 2], ay[c + 2])) {
            for (int k = 0; k < 3; ++k) d[k] = 0.25f * ((v(0)[k] + v(2)[k]) + (v(1)[k] + v(3)[k]));
          } else if (edge || centre) {
            const int p = edge ? e : c;
            for (int k = 0; k < 3; ++k) d[k] = 0.5f * (v(p)[k] + v(p + 2)[k]);
          } else {
            continue;  // left to the neighbours' mean
          }
          base_known[at(i, j)] = 1;
          ++filled;
        }
    }
    return filled;
  }

  // The points of level L in row r of the ring whose x lies in [xa, xb] (xa a multiple of 8
  // or 0, xb a multiple of 8 or wp - 1; the whole row is [0, wp - 1]).
  template <int L>
  void level_row(int r, float* ring, int xa, int xb) const {
    constexpr int k = 3 - (L + 1) / 2, s = 1 << k, step = 2 * s;
    constexpr ptrdiff_t S3 = 3 * s, STEP3 = 3 * step;
    const size_t rs = ring_stride;
    float* const mid = ring + size_t(r & (kRingRows - 1)) * rs;
    const bool has_up = r - s >= 0, has_dn = r + s < hp;
    const float* const up = ring + size_t((r - s) & (kRingRows - 1)) * rs;  // read only when has_up
    const float* const dn = ring + size_t((r + s) & (kRingRows - 1)) * rs;
    const uint8_t* const cm = &cell[fi(0, r)];
    const uint8_t* const cu = &cell[fi(0, r - s)];  // margin rows when outside
    const uint8_t* const cd = &cell[fi(0, r + s)];
    const float* const vmid = svals + (r < h ? size_t(r) * size_t(w) * 3 : 0);  // read only for samples
    const int xend = std::min(wp, xb + 1);  // one past the last x of the range
    if constexpr (L & 1) {
      // Square centres x = s, 3s, ...; the centre pair alternates along the row: pair 0
      // (anchors 0 and 2) where (x - s) / 2s + (r - s) / 2s is odd.
      const int J = (r - s) >> (k + 1);
      auto point = [&](int x, bool pair0) {
        float* d = mid + size_t(x) * 3;
        const uint8_t c = cm[x];
        if (c & kStateBits) {
          copy3(d, vmid + size_t(x) * 3);
          return;
        }
        const float* a0 = up + size_t(x - s) * 3;
        const float* a3 = dn + size_t(x - s) * 3;
        const float* a1 = a0 + 2 * S3;
        const float* a2 = a3 + 2 * S3;
        bool all = L == 1 || (c & kNeededBit);
        if (!all)
          all = pair0 ? (cu[x - s] & kKnownBits) && (cd[x + s] & kKnownBits)
                      : (cu[x + s] & kKnownBits) && (cd[x - s] & kKnownBits);
        if (all)
          mean4(d, a0, a1, a2, a3);
        else if (pair0)
          mean2(d, a1, a3);
        else
          mean2(d, a0, a2);
      };
      int x = xa + s;
      const bool pair0 = J & 1;  // at i = 0, and at every x = s + 8m
      if constexpr (L == 5) {
        // Eight pixels at a time: four points with no sample or needed bit, and no known
        // anchor in the row above (or below), all take their edge pair.
        for (int x0 = xa; x0 + 8 < xend; x0 += 8, x = x0 + 1) {
          const uint64_t a = load8(cm + x0), u = load8(cu + x0), v = load8(cd + x0);
          if ((a & kOddBytes & rep8(kStateBits | kNeededBit)) == 0 &&
              (((u & kEvenBytes & rep8(kKnownBits)) == 0 && !(cu[x0 + 8] & kKnownBits)) ||
               ((v & kEvenBytes & rep8(kKnownBits)) == 0 && !(cd[x0 + 8] & kKnownBits)))) {
            float* d = mid + size_t(x0 + 1) * 3;
            const float* uu = up + size_t(x0) * 3;
            const float* dd = dn + size_t(x0) * 3;
            for (int j = 0; j < 4; ++j, d += 6, uu += 6, dd += 6) {
              if (pair0 == !(j & 1))
                mean2(d, uu + 6, dd);  // anchors 1 and 3
              else
                mean2(d, uu, dd + 6);  // anchors 0 and 2
            }
            continue;
          }
          for (int j = 0; j < 4; ++j) point(x0 + 1 + 2 * j, pair0 == !(j & 1));
        }
      }
      for (int i = (x - s) / step; x < xend; x += step, ++i) point(x, pair0 == !(i & 1));
    } else if (((r >> k) & 1) == 0) {
      // On a row of the coarser lattice, x = s, 3s, ...: the centre pair is vertical, the
      // edge pair horizontal.
      const ptrdiff_t at = ptrdiff_t(xa) * 3 + S3;
      float* d = mid + at;
      const float* u = up + at;
      const float* v = dn + at;
      const float* src = vmid + at;
      if (has_up && has_dn) {
        int x = xa + s;
        if constexpr (L == 6) {
          // Eight pixels at a time: four points with no sample or needed bit and no known
          // anchor above (or below) take their edge pair.
          for (int x0 = xa; x0 + 8 < xend; x0 += 8) {
            const uint64_t a = load8(cm + x0), ku = load8(cu + x0), kd = load8(cd + x0);
            if ((a & kOddBytes & rep8(kStateBits | kNeededBit)) == 0 &&
                ((ku & kOddBytes & rep8(kKnownBits)) == 0 || (kd & kOddBytes & rep8(kKnownBits)) == 0)) {
              mean2(d, d - 3, d + 3);
              mean2(d + 6, d + 3, d + 9);
              mean2(d + 12, d + 9, d + 15);
              mean2(d + 18, d + 15, d + 21);
            } else {
              for (int j = 0; j < 4; ++j) {
                float* e = d + 6 * j;
                const int xx = x0 + 1 + 2 * j;
                const uint8_t c = cm[xx];
                if (c & kStateBits)
                  copy3(e, src + 6 * j);
                else if ((c & kNeededBit) || ((cu[xx] & kKnownBits) && (cd[xx] & kKnownBits)))
                  mean4(e, e - 3, u + 6 * j, e + 3, v + 6 * j);
                else
                  mean2(e, e - 3, e + 3);
              }
            }
            d += 24, u += 24, v += 24, src += 24, x = x0 + 9;
          }
        }
        for (; x < xend; x += step, d += STEP3, u += STEP3, v += STEP3, src += STEP3) {
          const uint8_t c = cm[x];
          if (c & kStateBits)
            copy3(d, src);
          else if ((c & kNeededBit) || ((cu[x] & kKnownBits) && (cd[x] & kKnownBits)))
            mean4(d, d - S3, u, d + S3, v);
          else
            mean2(d, d - S3, d + S3);
        }
      } else {  // the grid's top or bottom border: along it
        for (int x = xa + s; x < xend; x += step, d += STEP3, src += STEP3) {
          if (cm[x] & kStateBits)
            copy3(d, src);
          else
            mean2(d, d - S3, d + S3);
        }
      }
    } else {
      // Between rows of the coarser lattice, x = 0, 2s, ..., wp - 1: the centre pair is
      // horizontal; on the grid's left and right borders, the vertical pair alone.
      auto border = [&](int x) {
        float* d = mid + size_t(x) * 3;
        if (cm[x] & kStateBits)
          copy3(d, vmid + size_t(x) * 3);
        else
          mean2(d, up + size_t(x) * 3, dn + size_t(x) * 3);
      };
      if (xa == 0) border(0);
      int x = xa == 0 ? step : xa;
      const ptrdiff_t at = ptrdiff_t(x) * 3;
      float* d = mid + at;
      const float* u = up + at;
      const float* v = dn + at;
      const float* src = vmid + at;
      auto inner = [&](int x, float* d, const float* u, const float* v, const float* src) {
        const uint8_t c = cm[x];
        if (c & kStateBits)
          copy3(d, src);
        else if ((c & kNeededBit) || ((cm[x - s] & kKnownBits) && (cm[x + s] & kKnownBits)))
          mean4(d, d - S3, u, d + S3, v);
        else
          mean2(d, u, v);
      };
      const int inner_end = std::min(wp - 1, xend);  // wp - 1 is the border's
      if constexpr (L == 6) {
        for (; x < 8 && x < inner_end; x += step, d += STEP3, u += STEP3, v += STEP3, src += STEP3) inner(x, d, u, v, src);
        // Eight pixels at a time: four points with no sample or needed bit and no known
        // neighbour on the row take their vertical pair.
        for (; x + 8 < xend && x + 8 < wp; x += 8, d += 24, u += 24, v += 24, src += 24) {
          const uint64_t a = load8(cm + x);
          if ((a & kEvenBytes & rep8(kStateBits | kNeededBit)) == 0 && (a & kOddBytes & rep8(kKnownBits)) == 0 &&
              !(cm[x - 1] & kKnownBits)) {
            mean2(d, u, v);
            mean2(d + 6, u + 6, v + 6);
            mean2(d + 12, u + 12, v + 12);
            mean2(d + 18, u + 18, v + 18);
          } else {
            for (int j = 0; j < 4; ++j) inner(x + 2 * j, d + 6 * j, u + 6 * j, v + 6 * j, src + 6 * j);
          }
        }
      }
      for (; x < inner_end; x += step, d += STEP3, u += STEP3, v += STEP3, src += STEP3) {
        const uint8_t c = cm[x];
        if (c & kStateBits)
          copy3(d, src);
        else if ((c & kNeededBit) || ((cm[x - s] & kKnownBits) && (cm[x + s] & kKnownBits)))
          mean4(d, d - S3, u, d + S3, v);
        else
          mean2(d, u, v);
      }
      if (xend >= wp) border(wp - 1);
    }
  }

  void level_row(int level, int r, float* ring, int xa, int xb) const {
    switch (level) {
      case 1: level_row<1>(r, ring, xa, xb); break;
      case 2: level_row<2>(r, ring, xa, xb); break;
      case 3: level_row<3>(r, ring, xa, xb); break;
      case 4: level_row<4>(r, ring, xa, xb); break;
      case 5: level_row<5>(r, ring, xa, xb); break;
      default: level_row<6>(r, ring, xa, xb); break;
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

  // Step 3 for frame rows [y0, y1) (y0 a multiple of 8), written to the output (where there
  // is one) and shown to `on_row` (null: none) from the ring.
  void sweep(int y0, int y1, float* ring, const FinishedRow* on_row) const {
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
        } else if (!skip_background) {
          level_row(level, r, ring, 0, wp - 1);
        } else if (const auto [xa, xb] = band_columns[size_t(r / kPatternBase)]; xa <= xb) {
          level_row(level, r, ring, xa, xb);
        }
      }
      const int e = Y - kMaxLag;
      if (e >= y0 && e < y1) {
        const float* row = ring + size_t(e & (kRingRows - 1)) * ring_stride;
        if (outp) emit(outp + size_t(e) * row_floats, row, row_floats);
        if (on_row) (*on_row)(e, row);
      }
    }
    _mm_sfence();
  }
};

FractalReconstructor::FractalReconstructor() : impl_(std::make_unique<Impl>()) {}
FractalReconstructor::~FractalReconstructor() = default;
FractalReconstructor::FractalReconstructor(FractalReconstructor&&) noexcept = default;
FractalReconstructor& FractalReconstructor::operator=(FractalReconstructor&&) noexcept = default;

void FractalReconstructor::set_max_chunks(int n) { impl_->max_chunks = std::max(0, n); }

ReconstructStats FractalReconstructor::reconstruct(const SampleSet& samples, ImageRGBf& out,
                                                   const FinishedRow& on_row) {
  const int w = samples.width(), h = samples.height();
  if (out.width != w || out.height != h) out = ImageRGBf(w, h);
  return reconstruct_into(samples, out.rgb.data(), on_row, false);
}

ReconstructStats FractalReconstructor::reconstruct_rows(const SampleSet& samples, const FinishedRow& on_row,
                                                        bool skip_background) {
  if (!on_row) throw std::invalid_argument("reconstruct_rows: needs a row callback");
  return reconstruct_into(samples, nullptr, on_row, skip_background);
}

ReconstructStats FractalReconstructor::reconstruct_into(const SampleSet& samples, float* out,
                                                        const FinishedRow& on_row, bool skip_background) {
  ReconstructStats stats;
  const int w = samples.width(), h = samples.height();
  if (w <= 0 || h <= 0) return stats;
  // A view traced to its end has nothing to reconstruct: every pixel is its sample. Marking
  // activates every traced point, the most it ever does, for nothing.
  if (std::find(samples.state.begin(), samples.state.end(), SampleState::Missing) == samples.state.end()) {
    const size_t row_floats = size_t(w) * 3;
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& r) {
      for (int y = r.begin(); y < r.end(); ++y) {
        const float* row = samples.values.rgb.data() + size_t(y) * row_floats;
        if (out) std::memcpy(out + size_t(y) * row_floats, row, row_floats * sizeof(float));
        if (on_row) on_row(y, row);
      }
    });
    return stats;
  }
  Impl& m = *impl_;
  m.resize(w, h);
  m.state = samples.state.data();
  m.svals = samples.values.rgb.data();
  m.outp = out;
  m.skip_background = skip_background && !out;
  if (m.skip_background) m.row_extent.resize(size_t(h));

  const size_t samples_total = m.build_cells();
  if (m.skip_background) m.plan_background_skip();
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
    m.sweep(c * rows, std::min(h, (c + 1) * rows), ring.data(), on_row ? &on_row : nullptr);
  });
  return stats;
}

namespace {

// One workspace per thread, shared by both entry points; a nested call on the same thread (a
// task stolen while this one waits inside parallel_for) gets a workspace of its own.
ReconstructStats with_workspace(const std::function<ReconstructStats(FractalReconstructor&)>& run) {
  thread_local FractalReconstructor workspace;
  thread_local bool busy = false;
  if (busy) {
    FractalReconstructor local;
    return run(local);
  }
  busy = true;
  struct Release {
    ~Release() { busy = false; }
  } release;
  return run(workspace);
}

}  // namespace

ReconstructStats reconstruct_fractal(const SampleSet& samples, ImageRGBf& out, const FinishedRow& on_row) {
  return with_workspace([&](FractalReconstructor& r) { return r.reconstruct(samples, out, on_row); });
}

ReconstructStats reconstruct_fractal_rows(const SampleSet& samples, const FinishedRow& on_row, bool skip_background) {
  return with_workspace([&](FractalReconstructor& r) { return r.reconstruct_rows(samples, on_row, skip_background); });
}

}  // namespace hardline
