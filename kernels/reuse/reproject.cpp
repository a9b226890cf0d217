#include "reuse/reproject.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include "trace/optics.h"

namespace hardline {

namespace {

constexpr uint64_t kNone = ~uint64_t(0);

uint32_t float_bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return b;  // ordered like the floats for f >= 0
}

float bits_float(uint32_t b) {
  float f;
  std::memcpy(&f, &b, 4);
  return f;
}

constexpr int kTile = 32;  // pixels a side of the tiles the z-buffer is worked in

// One view older, saturating.
void age_by_one(SurfaceSample& s) { s.age = uint16_t(std::min<int>(int(s.age) + 1, 65535)); }

// The farthest depth the coverage buffer sees in the 3x3 cells around frame pixel (x, y).
float farthest_around(const DepthBuffer& coverage, int scale, int x, int y) {
  const int bx = std::min(x / scale, coverage.width - 1), by = std::min(y / scale, coverage.height - 1);
  float far = 0.0f;
  for (int j = std::max(0, by - 1); j <= std::min(coverage.height - 1, by + 1); ++j)
    for (int i = std::max(0, bx - 1); i <= std::min(coverage.width - 1, bx + 1); ++i)
      far = std::max(far, coverage.at(i, j));
  return far;
}

}  // namespace

Highlights::Highlights(const TraceContext& ctx) : light(ctx.light), eye(ctx.rays.origin) {
  const auto& materials = ctx.scene.data().materials;
  lobes.resize(materials.size());
  for (size_t i = 0; i < materials.size(); ++i) {
    const Material& m = materials[i];
    Lobe& l = lobes[i];
    l.weight = ctx.shading.specular ? m.specular * ctx.shading.light_intensity : 0.0f;
    l.shininess = m.shininess;
    // Below this cosine the term is under 1e-4, a tenth of the darkest display code's step:
    // most of a surface is, and skips the pow.
    l.min_cos = l.weight > 1e-4f && l.shininess > 0.0f ? std::pow(1e-4f / l.weight, 1.0f / l.shininess) : 2.0f;
  }
}

glm::vec3 Highlights::radiance(const SurfaceSample& s) const {
  const glm::vec3 c = unpack_diffuse(s.diffuse);
  if (!(s.flags & SurfaceSample::kLit) || s.material >= lobes.size()) return c;
  const Lobe& l = lobes[s.material];
  if (l.min_cos > 1.0f) return c;
  const glm::vec3 n = unpack_unit_vector(s.normal);
  const float rv = -glm::dot(reflect_dir(-light, n), glm::normalize(s.position - eye));
  if (!(rv > l.min_cos)) return c;
  return c + glm::vec3(l.weight * std::pow(rv, l.shininess));
}

void SampleReuse::keep_last_view(const SampleSet& samples) {
  if (!samples.keeps_surfaces()) return;
  const uint8_t* state = reinterpret_cast<const uint8_t*>(samples.state.data());
  const size_t n = samples.state.size();
  for (size_t p0 = 0; p0 < n; p0 += 8) {
    const size_t p1 = std::min(n, p0 + 8);
    if (p1 - p0 == 8) {  // most of a frame holds no sample this view traced: eight states at a time
      uint64_t word;
      std::memcpy(&word, state + p0, 8);
      if (!SampleSet::ones_of(word)) continue;  // no Traced state
    }
    for (size_t p = p0; p < p1; ++p)
      if (samples.state[p] == SampleState::Traced && !samples.reused[p] && samples.surfaces[p].reusable())
        points_.push_back(samples.surfaces[p]);
  }
}

void SampleReuse::clear() {
  points_.clear();
  points_.shrink_to_fit();
  sorted_.clear();
  sorted_.shrink_to_fit();
}

size_t SampleReuse::bytes() const {
  return (points_.capacity() + sorted_.capacity()) * sizeof(SurfaceSample) + nearest_.capacity() * sizeof(uint64_t) +
         (pixel_.capacity() + tile_.capacity() + by_tile_.capacity()) * sizeof(uint32_t) +
         depth_.capacity() * sizeof(float) + keep_.capacity();
}

bool SampleReuse::nearer_neighbour(int x, int y, int w, int h, float than) const {
  if (!(than > 0.0f)) return false;
  const uint64_t bound = uint64_t(float_bits(than)) << 32;  // keys below it are nearer
  for (int j = std::max(0, y - 1); j <= std::min(h - 1, y + 1); ++j)
    for (int i = std::max(0, x - 1); i <= std::min(w - 1, x + 1); ++i)
      if (nearest_[size_t(j) * size_t(w) + size_t(i)] < bound) return true;  // read only while winners are judged
  return false;
}

void SampleReuse::keep_youngest(size_t capacity) {
  if (points_.size() <= capacity) return;
  // The age below which `capacity` points fit, from a histogram: the same points whatever the order of the work.
  std::vector<size_t> by_age(65536, 0);
  for (const SurfaceSample& s : points_) ++by_age[s.age];
  size_t fits = 0;
  int age = 0;
  while (age < 65535 && fits + by_age[size_t(age)] <= capacity) fits += by_age[size_t(age++)];
  size_t room_at_age = capacity - fits, out = 0;
  for (size_t i = 0; i < points_.size(); ++i) {
    const SurfaceSample& s = points_[i];
    if (s.age > age || (s.age == age && room_at_age == 0)) continue;
    if (s.age == age) --room_at_age;
    points_[out++] = s;
  }
  points_.resize(out);
}

ReuseStats SampleReuse::reproject(const TraceContext& ctx, const DepthBuffer& coverage, int scale, SampleSet& samples,
                                  const ReuseOptions& options) {
  ReuseStats stats;
  const int w = samples.width(), h = samples.height();
  if (!samples.keeps_surfaces()) samples.keep_surfaces();
  std::fill(samples.reused.begin(), samples.reused.end(), uint8_t(0));
  stats.kept = points_.size();
  if (points_.empty()) return stats;
  const size_t pixels = size_t(w) * size_t(h), n = points_.size();
  if (nearest_.size() != pixels) nearest_.assign(pixels, kNone);
  pixel_.resize(n);
  keep_.assign(n, 0);
  const ScreenProjection to_screen(ctx.rays, w, h);
  const glm::vec3 eye = ctx.rays.origin;
  const int max_age = std::clamp(options.max_age, 0, 65535);
  constexpr uint32_t kNoPixel = ~uint32_t(0);
  constexpr size_t kGrain = 4096;
  depth_.resize(n);
  tile_.resize(n);
  const int tiles_x = (w + kTile - 1) / kTile, tiles_y = (h + kTile - 1) / kTile;
  const size_t tiles = size_t(tiles_x) * size_t(tiles_y);

  // 1. Every point to its pixel in the new view.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i) {
      pixel_[i] = kNoPixel;
      const SurfaceSample& s = points_[i];
      if (s.age >= max_age) continue;
      glm::vec2 px;
      float depth;
      if (!to_screen.project(s.position, px, depth)) continue;
      if (!(px.x >= 0.0f && px.y >= 0.0f && px.x < float(w) && px.y < float(h))) continue;
      if (!faces(s.geometric, eye - s.position)) continue;  // its back
      pixel_[i] = uint32_t(int(px.y)) * uint32_t(w) + uint32_t(int(px.x));
      depth_[i] = depth;
      tile_[i] = uint32_t(int(px.y) / kTile * tiles_x + int(px.x) / kTile);
    }
  });

  // 2. The points by tile of the new view, so that each tile's work stays in cache and needs
  // no atomics (at random, each point's locked z-buffer update was a cache miss the core
  // could not overlap with the next).
  tile_begin_.assign(tiles + 1, 0);
  for (size_t i = 0; i < n; ++i)
    if (pixel_[i] != kNoPixel) ++tile_begin_[tile_[i] + 1];
  for (size_t t = 0; t < tiles; ++t) tile_begin_[t + 1] += tile_begin_[t];
  by_tile_.resize(tile_begin_[tiles]);
  {
    std::vector<size_t>& next = tile_next_;
    next.assign(tile_begin_.begin(), tile_begin_.end() - 1);
    for (size_t i = 0; i < n; ++i)
      if (pixel_[i] != kNoPixel) by_tile_[next[tile_[i]]++] = uint32_t(i);
  }
  stats.landed = by_tile_.size();
  auto each_tile = [&](auto&& work) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tiles, 4), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t t = r.begin(); t < r.end(); ++t) work(by_tile_.data() + tile_begin_[t], by_tile_.data() + tile_begin_[t + 1]);
    });
  };

  // 3. Of the points on one pixel the nearest wins (ties: the first in the store).
  each_tile([&](const uint32_t* first, const uint32_t* last) {
    for (const uint32_t* it = first; it != last; ++it) {
      const uint64_t key = (uint64_t(float_bits(depth_[*it])) << 32) | uint64_t(*it);
      uint64_t& slot = nearest_[pixel_[*it]];
      slot = std::min(slot, key);
    }
  });

  // 4. Each pixel's winner tested against the new view's coverage, depth and neighbours, then
  // taken in; the others on a taken pixel stay in the store when they lie on its surface.
  const bool depth_test = !coverage.depth.empty() && scale >= 1;
  const Highlights highlights(ctx);
  const float bias = options.bias >= 0.0f ? options.bias : 2e-3f * ctx.scene.bounds().radius();
  tbb::combinable<std::array<size_t, 3>> counts([] { return std::array<size_t, 3>{0, 0, 0}; });
  each_tile([&](const uint32_t* first, const uint32_t* last) {
    auto& c = counts.local();
    for (const uint32_t* it = first; it != last; ++it) {
      const uint32_t i = *it, q = pixel_[i];
      if ((nearest_[q] & 0xFFFFFFFFu) != i) continue;  // not the winner
      const int x = int(q % uint32_t(w)), y = int(q / uint32_t(w));
      if (samples.state[q] == SampleState::Background) {
        ++c[1];
        continue;
      }
      const float depth = depth_[i];
      if ((depth_test && depth > farthest_around(coverage, scale, x, y) * (1.0f + options.depth_tolerance) + bias) ||
          nearer_neighbour(x, y, w, h, (depth - bias) / (1.0f + options.neighbour_gap))) {
        ++c[2];
        continue;
      }
      SurfaceSample& s = points_[i];
      age_by_one(s);
      const glm::vec3 v = highlights.radiance(s);
      const float rgb[3] = {v.x, v.y, v.z};
      // Not its surface: samples.surfaces is for what this view traces (the point is in the store).
      samples.set(x, y, rgb, SampleState::Traced);
      samples.reused[q] = 1;
      keep_[i] = 1;
      ++c[0];
    }
    for (const uint32_t* it = first; it != last; ++it) {
      const uint32_t i = *it, q = pixel_[i];
      if (keep_[i] || !samples.reused[q]) continue;
      const float winner = bits_float(uint32_t(nearest_[q] >> 32));
      if (depth_[i] <= winner * (1.0f + options.depth_tolerance) + bias) {
        age_by_one(points_[i]);
        keep_[i] = 1;
      }
    }
  });
  counts.combine_each([&](const std::array<size_t, 3>& c) {
    stats.reused += c[0];
    stats.background += c[1];
    stats.occluded += c[2];
  });
  // The z-buffer cleared for the next view.
  each_tile([&](const uint32_t* first, const uint32_t* last) {
    for (const uint32_t* it = first; it != last; ++it) nearest_[pixel_[*it]] = kNone;
  });

  // 5. The store keeps what stayed, in the new view's tile order, so that the next view's
  // passes read it nearly in order (in the order it was traced they missed the cache at
  // nearly every point). The last view's traced samples join it at the end (keep_last_view).
  sorted_.clear();
  for (const uint32_t i : by_tile_)
    if (keep_[i]) sorted_.push_back(points_[i]);
  points_.swap(sorted_);
  keep_youngest(size_t(std::max(0.0f, options.points_per_pixel) * float(pixels)));
  stats.stored = points_.size();
  return stats;
}

}  // namespace hardline
