#include "trace/volume_render.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>
#include <tbb/parallel_for.h>

#include "trace/trace_context.h"
#include "trace/volume_scan.h"

namespace hardline {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// The march counts grid samples in a float: past 2^24 one more would not change it.
constexpr float kMaxSamples = 16777216.0f - 16.0f;

// A world ray in the volume's local index space (0 = VolumeData::origin; the affine map
// keeps t). `finite` is false for a ray with a component infinite or NaN: the sum of the
// components is then not finite (nor for components near FLT_MAX, which no real ray has);
// std::isfinite per component cost 200 instructions a ray.
struct LocalRay {
  glm::vec3 o, d;
  bool finite;
};
inline LocalRay local_ray(const VolumeData& v, const glm::vec3& origin, const glm::vec3& dir) {
  const glm::vec3 o = v.inverse * (origin - v.translation) - glm::vec3(v.origin);
  const glm::vec3 d = v.inverse * dir;
  const float sum = o.x + o.y + o.z + d.x + d.y + d.z;
  return {o, d, sum - sum == 0.0f};
}

// The smallest voxel spacing in world units: the reference length of TF opacities and steps.
float reference_length(const VolumeData& v) {
  return std::min({glm::length(v.linear[0]), glm::length(v.linear[1]), glm::length(v.linear[2])});
}

// The trilinear cell of local index-space point p (clamped into the sample box): its low
// corner's sample index and p's weights in it.
struct Cell {
  size_t index;
  int i, j, k;
  float fx, fy, fz;
};
inline Cell cell_at(const VolumeData& v, glm::vec3 p) {
  const float mx = float(v.dims.x - 1), my = float(v.dims.y - 1), mz = float(v.dims.z - 1);
  p.x = p.x < 0.0f ? 0.0f : (p.x > mx ? mx : p.x);
  p.y = p.y < 0.0f ? 0.0f : (p.y > my ? my : p.y);
  p.z = p.z < 0.0f ? 0.0f : (p.z > mz ? mz : p.z);
  int i = int(p.x), j = int(p.y), k = int(p.z);
  i = i > v.dims.x - 2 ? v.dims.x - 2 : i;
  j = j > v.dims.y - 2 ? v.dims.y - 2 : j;
  k = k > v.dims.z - 2 ? v.dims.z - 2 : k;
  return {v.index(i, j, k), i, j, k, p.x - float(i), p.y - float(j), p.z - float(k)};
}

inline float trilinear(const VolumeData& v, const Cell& cell) {
  const size_t sx = 1, sy = size_t(v.dims.x), sz = size_t(v.dims.x) * size_t(v.dims.y);
  const float* c = &v.values[cell.index];
  const float c00 = c[0] + (c[sx] - c[0]) * cell.fx;
  const float c10 = c[sy] + (c[sy + sx] - c[sy]) * cell.fx;
  const float c01 = c[sz] + (c[sz + sx] - c[sz]) * cell.fx;
  const float c11 = c[sz + sy] + (c[sz + sy + sx] - c[sz + sy]) * cell.fx;
  const float c0 = c00 + (c10 - c00) * cell.fy;
  const float c1 = c01 + (c11 - c01) * cell.fy;
  return c0 + (c1 - c0) * cell.fz;
}

inline float trilinear(const VolumeData& v, glm::vec3 p) { return trilinear(v, cell_at(v, p)); }

// Central differences of the trilinear field one voxel apart, T(q + e) - T(q - e) per axis.
// A whole-voxel shift keeps the weights, so away from the box's faces this is the trilinear
// blend of the sample differences: 32 samples read once instead of six lookups of eight.
// At the box's faces, where the shifted points are clamped: six lookups.
[[gnu::noinline]] glm::vec3 gradient_at_faces(const VolumeData& v, const glm::vec3& q) {
  return glm::vec3(trilinear(v, q + glm::vec3(1, 0, 0)) - trilinear(v, q - glm::vec3(1, 0, 0)),
                   trilinear(v, q + glm::vec3(0, 1, 0)) - trilinear(v, q - glm::vec3(0, 1, 0)),
                   trilinear(v, q + glm::vec3(0, 0, 1)) - trilinear(v, q - glm::vec3(0, 0, 1)));
}

inline glm::vec3 gradient(const VolumeData& v, const glm::vec3& q) {
  if (!(q.x >= 1.0f && q.x < float(v.dims.x - 2) && q.y >= 1.0f && q.y < float(v.dims.y - 2) && q.z >= 1.0f &&
        q.z < float(v.dims.z - 2)))
    return gradient_at_faces(v, q);
  const Cell cell = cell_at(v, q);
  const ptrdiff_t sy = v.dims.x, sz = ptrdiff_t(v.dims.x) * v.dims.y;
  const float* c = &v.values[cell.index];
  // The difference along stride s at corner offset o, blended along that axis by f.
  const auto diff = [c](ptrdiff_t o, ptrdiff_t s, float f) {
    const float d0 = c[o + s] - c[o - s], d1 = c[o + 2 * s] - c[o];
    return d0 + (d1 - d0) * f;
  };
  const auto bilerp = [](float a00, float a10, float a01, float a11, float f, float g) {
    const float a0 = a00 + (a10 - a00) * f, a1 = a01 + (a11 - a01) * f;
    return a0 + (a1 - a0) * g;
  };
  const float fx = cell.fx, fy = cell.fy, fz = cell.fz;
  return glm::vec3(bilerp(diff(0, 1, fx), diff(sy, 1, fx), diff(sz, 1, fx), diff(sy + sz, 1, fx), fy, fz),
                   bilerp(diff(0, sy, fy), diff(1, sy, fy), diff(sz, sy, fy), diff(1 + sz, sy, fy), fx, fz),
                   bilerp(diff(0, sz, fz), diff(1, sz, fz), diff(sy, sz, fz), diff(1 + sy, sz, fz), fx, fy));
}

// Slab test of p + t d against [lo, hi]; returns the overlap with [t0, t1].
inline bool slab(const glm::vec3& p, const glm::vec3& d, const glm::vec3& lo, const glm::vec3& hi, float& t0,
                 float& t1) {
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0f) {
      if (p[a] < lo[a] || p[a] > hi[a]) return false;
      continue;
    }
    const float inv = 1.0f / d[a];
    float ta = (lo[a] - p[a]) * inv, tb = (hi[a] - p[a]) * inv;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1;
}

inline size_t brick_index(const VolumeData& v, int bx, int by, int bz) {
  return (size_t(bz) * size_t(v.bricks.y) + size_t(by)) * size_t(v.bricks.x) + size_t(bx);
}

inline size_t block_index(const VolumeData& v, const glm::ivec3& c) {
  return (size_t(c.z) * size_t(v.step_blocks.y) + size_t(c.y)) * size_t(v.step_blocks.x) + size_t(c.x);
}

// Amanatides and Woo's 3D DDA over a grid of `side`-voxel cells, `count` per axis: from the
// cell holding o + t_begin d, visit(cell, t_exit) for each cell the ray passes, in order,
// until visit returns false or the ray leaves the grid (the last cell's t_exit is +inf).
template <class Visit>
void walk_grid(const glm::vec3& o, const glm::vec3& d, float t_begin, int side, const glm::ivec3& count,
               Visit&& visit) {
  const glm::vec3 p = o + d * t_begin;
  glm::ivec3 cell, step;
  glm::vec3 t_next, t_delta;
  for (int a = 0; a < 3; ++a) {
    cell[a] = std::clamp(int(std::floor(p[a] / float(side))), 0, count[a] - 1);
    step[a] = d[a] > 0.0f ? 1 : (d[a] < 0.0f ? -1 : 0);
    if (step[a] == 0) {
      t_next[a] = t_delta[a] = kInf;
      continue;
    }
    const float face = float((cell[a] + (step[a] > 0 ? 1 : 0)) * side);
    t_next[a] = (face - o[a]) / d[a];
    t_delta[a] = float(side) / std::abs(d[a]);
    if (!(t_next[a] < kInf && t_delta[a] < kInf)) t_next[a] = kInf;  // too small to move along
  }
  if (!(std::min(t_next.x, std::min(t_next.y, t_next.z)) < kInf)) {  // a direction of ~0: never leaves
    visit(cell, kInf);
    return;
  }
  for (;;) {
    const int a = t_next.x <= t_next.y ? (t_next.x <= t_next.z ? 0 : 2) : (t_next.y <= t_next.z ? 1 : 2);
    const int next = cell[a] + step[a];
    // The last cell's exit is open: what lies past the grid's last face (a sample on the
    // face itself, or inside the rounding of the summed exits) belongs to it.
    const bool last = next < 0 || next >= count[a];
    if (!visit(cell, last ? kInf : t_next[a]) || last) return;
    cell[a] = next;
    t_next[a] += t_delta[a];
  }
}

// The longest a step of `step` reference lengths can be along any index axis, in voxels:
// the step's world vector w has index components row_a(inverse) . w.
float longest_index_step(const VolumeData& v, float step) {
  const glm::mat3 rows = glm::transpose(v.inverse);
  const float row = std::max({glm::length(rows[0]), glm::length(rows[1]), glm::length(rows[2])});
  return step * reference_length(v) * row;
}

}  // namespace

VolumeOccupancy compute_occupancy(const VolumeData& v, const VolumeStyle& style) {
  const TransferFunction& tf = style.tf();
  // The march's own normalisation (a multiply, not VolumeData::normalized's divide), so a
  // range's ends classify as the march's samples of those values do.
  const float inv_range = 1.0f / (v.tf_hi - v.tf_lo);
  const auto normalized = [&](float x) { return (x - v.tf_lo) * inv_range; };
  VolumeOccupancy occ;
  occ.occupied.assign(v.brick_min.size(), 0);
  glm::ivec3 lo(std::numeric_limits<int>::max()), hi(-1);
  for (int bz = 0; bz < v.bricks.z; ++bz)
    for (int by = 0; by < v.bricks.y; ++by)
      for (int bx = 0; bx < v.bricks.x; ++bx) {
        const size_t b = brick_index(v, bx, by, bz);
        // Widened by a bin of the pre-integration table, whose bilinear lookup reads that far:
        // a step between skipped bricks is then exactly transparent, skipped or marched.
        constexpr float bin = 1.0f / float(VolumeStyle::kPreintegrated - 1);
        if (!(tf.max_opacity(normalized(v.brick_min[b]) - bin, normalized(v.brick_max[b]) + bin) > 0.0f)) continue;
        occ.occupied[b] = 1;
        lo = glm::min(lo, glm::ivec3(bx, by, bz));
        hi = glm::max(hi, glm::ivec3(bx, by, bz));
      }
  occ.any = hi.x >= 0;
  if (occ.any) {
    occ.box_lo = glm::vec3(lo * kBrickSize);
    occ.box_hi = glm::min(glm::vec3((hi + glm::ivec3(1)) * kBrickSize), glm::vec3(v.dims - glm::ivec3(1)));
    // The neighbourhood covers where a step's front can be only for steps up to a voxel.
    if (longest_index_step(v, style.options().step) <= 1.0f + 1e-5f) {
      const size_t blocks = v.step_block_min.size();
      occ.clear_blocks.assign((blocks + 63) / 64, 0);
      tbb::parallel_for(size_t(0), occ.clear_blocks.size(), [&](size_t w) {  // a word per task: no races
        uint64_t word = 0;
        for (size_t c = w * 64; c < std::min(blocks, w * 64 + 64); ++c)
          if (style.clear_segment(normalized(v.step_block_min[c]), normalized(v.step_block_max[c])))
            word |= uint64_t(1) << (c & 63);
        occ.clear_blocks[w] = word;
      });
    }
  }
  return occ;
}

VolumeStyle::VolumeStyle(TransferFunction tf, const VolumeStyleOptions& options)
    : tf_(std::move(tf)), options_(options) {
  if (tf_.empty()) throw TransferFunctionError("volume style: the transfer function is empty");
  if (!(options_.step > 0.0f) || !std::isfinite(options_.step) || options_.step > 64.0f)
    throw TransferFunctionError("volume sample step must be in (0, 64] voxels, got " + std::to_string(options_.step));
  if (!(options_.termination > 0.0f) || options_.termination > 1.0f)
    throw TransferFunctionError("early-termination opacity must be in (0, 1]");
  // The transfer function as extinction per reference length: a voxel-length opacity a is
  // sigma = -ln(1 - a), so a length L has opacity 1 - exp(-sigma L) (1 - (1 - a)^L).
  constexpr int kLut = TransferFunction::kLutSize;
  std::vector<float> sigma(kLut);
  std::vector<glm::vec3> colour(kLut);
  for (int k = 0; k < kLut; ++k) {
    const glm::vec4 c = tf_.lookup(float(k) / float(kLut - 1));
    sigma[size_t(k)] = -std::log(std::max(1e-6f, 1.0f - c.a));
    colour[size_t(k)] = glm::vec3(c);
  }
  // Each step front-to-back in sub-steps, one per table bin the value crosses (at most
  // kMaxSubsteps): 1.8 M sub-steps in all, a few ms. Equal ends take one, the exact
  // point-sampled step, so a constant region composites as before.
  constexpr int N = kPreintegrated, kMaxSubsteps = 32;
  // A bin has opacity when a LUT entry a step's sub-samples may read around it does (one bin
  // either side, so the bilinear cells next to a clear step are clear too).
  next_opaque_bin_.assign(size_t(N) + 1, N + 1);
  for (int k = N - 1; k >= 0; --k) {
    const int first = std::max(0, int(std::floor(float(k - 1) / float(N - 1) * float(kLut - 1))));
    const int last = std::min(kLut - 1, int(std::ceil(float(k + 1) / float(N - 1) * float(kLut - 1))));
    bool opaque = false;
    for (int e = first; e <= last && !opaque; ++e) opaque = sigma[size_t(e)] > 0.0f;
    next_opaque_bin_[size_t(k)] = opaque ? k : next_opaque_bin_[size_t(k) + 1];
  }
  preintegrated_.resize(size_t(N) * N);
  centre_.resize(size_t(N) * N);
  tbb::parallel_for(0, N, [&](int i) {
    for (int j = 0; j < N; ++j) {
      const int m = std::min(std::abs(j - i) + 1, kMaxSubsteps);
      const float length = options_.step / float(m);
      glm::vec3 rgb(0.0f);
      float alpha = 0.0f, moment = 0.0f;
      for (int k = 0; k < m; ++k) {
        const float u = (float(i) + float(j - i) * (float(k) + 0.5f) / float(m)) / float(N - 1);
        const float x = u * float(kLut - 1);
        const int lo = std::min(int(x), kLut - 2);
        const float f = x - float(lo);
        const float s = sigma[size_t(lo)] + (sigma[size_t(lo) + 1] - sigma[size_t(lo)]) * f;
        if (!(s > 0.0f)) continue;
        const glm::vec3 c = colour[size_t(lo)] + (colour[size_t(lo) + 1] - colour[size_t(lo)]) * f;
        const float a = (1.0f - alpha) * (1.0f - std::exp(-s * length));
        rgb += c * a;
        alpha += a;
        moment += a * (float(k) + 0.5f) / float(m);
      }
      preintegrated_[size_t(i) * N + size_t(j)] = glm::vec4(rgb, alpha);
      centre_[size_t(i) * N + size_t(j)] = alpha > 0.0f ? moment / alpha : 1.0f;
    }
  });
}

const VolumeOccupancy& VolumeStyle::occupancy(const std::shared_ptr<const VolumeData>& volume) const {
  const CacheEntry* e = cached_.load(std::memory_order_acquire);
  if (e && e->volume == volume) return e->occupancy;
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& entry : entries_)
    if (entry->volume == volume) {
      cached_.store(entry.get(), std::memory_order_release);
      return entry->occupancy;
    }
  entries_.push_back(std::make_unique<const CacheEntry>(CacheEntry{volume, compute_occupancy(*volume, *this)}));
  cached_.store(entries_.back().get(), std::memory_order_release);
  return entries_.back()->occupancy;
}

const std::shared_ptr<const VolumeStyle>& default_volume_style() {
  static const std::shared_ptr<const VolumeStyle> style =
      std::make_shared<const VolumeStyle>(transfer_function_preset(kDefaultTransferFunction));
  return style;
}

const VolumeStyle& volume_style_of(const ShadingSettings& shading) {
  return shading.volume ? *shading.volume : *default_volume_style();
}

bool volume_ray_box(const VolumeData& v, const VolumeOccupancy& occ, const glm::vec3& origin, const glm::vec3& dir,
                    float& t0, float& t1) {
  const LocalRay ray = local_ray(v, origin, dir);
  t0 = 0.0f;
  t1 = kInf;
  return occ.any && ray.finite && slab(ray.o, ray.d, occ.box_lo, occ.box_hi, t0, t1);
}

bool volume_ray_occupied(const VolumeData& v, const VolumeOccupancy& occ, const glm::vec3& origin,
                         const glm::vec3& dir) {
  const LocalRay ray = local_ray(v, origin, dir);
  const glm::vec3 o = ray.o, d = ray.d;
  float t0 = 0.0f, t1 = kInf;
  if (!occ.any || !ray.finite || !slab(o, d, occ.box_lo, occ.box_hi, t0, t1)) return false;
  // Brick to brick, and inside an occupied brick block to block: every sample the march
  // takes lies in a block the ray passes, and one in a clear block adds nothing.
  bool met = false;
  float t_enter = t0;
  walk_grid(o, d, t0, kBrickSize, v.bricks, [&](const glm::ivec3& b, float t_exit) {
    if (occ.occupied[brick_index(v, b.x, b.y, b.z)]) {
      if (occ.clear_blocks.empty()) return !(met = true);
      const float t_end = std::min(t_exit, t1);
      walk_grid(o, d, t_enter, kStepBlock, v.step_blocks, [&](const glm::ivec3& c, float t_block_exit) {
        if (!occ.block_clear(block_index(v, c))) return !(met = true);
        return t_block_exit < t_end;
      });
      if (met) return false;
    }
    t_enter = t_exit;
    return t_exit <= t1;
  });
  return met;
}

glm::vec4 march_volume(const VolumeData& v, const VolumeStyle& style, const VolumeOccupancy& occ,
                       const glm::vec3& origin, const glm::vec3& dir, float t_near, float t_far,
                       const glm::vec3& light, const ShadingSettings& shading, uint64_t* samples) {
  glm::vec4 acc(0.0f);
  if (!occ.any || !(t_far > t_near)) return acc;
  const VolumeStyleOptions& opt = style.options();
  const LocalRay ray = local_ray(v, origin, dir);
  if (!ray.finite) return acc;
  const glm::vec3 o = ray.o, d = ray.d;
  // Sample positions sit on a grid anchored at the entry into the whole sample box, so
  // marching with and without skipping (and over the tight occupied box) samples the same t.
  float g0 = t_near, g1 = t_far;
  if (!slab(o, d, glm::vec3(0.0f), glm::vec3(v.dims - glm::ivec3(1)), g0, g1)) return acc;
  float t0 = t_near, t1 = t_far;
  if (!slab(o, d, occ.box_lo, occ.box_hi, t0, t1)) return acc;
  const float dir_len = glm::length(dir);
  if (!(dir_len > 0.0f)) return acc;
  const float dt = opt.step * reference_length(v) / dir_len;
  const glm::mat3 normal_map = glm::transpose(v.inverse);  // index gradient -> world gradient
  const glm::vec3 view = dir / dir_len;
  const glm::vec3 half = glm::normalize(light - view);
  const bool specular = shading.specular && opt.specular > 0.0f;
  // x^shininess: by squaring for a whole exponent (the default 32: five products, where powf
  // was a tenth of a shaded step), powf otherwise.
  const float shininess = opt.shininess;
  const int whole = shininess >= 1.0f && shininess <= 1024.0f && std::floor(shininess) == shininess ? int(shininess) : 0;
  const auto specular_power = [whole, shininess](float x) {
    if (whole == 0) return std::pow(x, shininess);
    float result = 1.0f;
    for (int e = whole; e > 0; e >>= 1, x *= x)
      if (e & 1) result *= x;
    return result;
  };
  const float ambient = shading.ambient_intensity, diffuse = shading.light_intensity;
  const float inv_range = 1.0f / (v.tf_hi - v.tf_lo);
  const float termination = opt.termination;

  float kf = std::ceil((t0 - g0) / dt - 0.5f);  // first k with g0 + (k + 0.5) dt >= t0
  if (kf < 0.0f) kf = 0.0f;
  const auto t_of = [&](float k) { return g0 + (k + 0.5f) * dt; };
  t1 = std::min(t1, t_of(kMaxSamples));  // every loop below ends, whatever the step
  uint64_t taken = 0;
  // The value at the grid sample before this one, which the step from it integrates over;
  // read again after a skip (or at the first sample) so skipping changes nothing.
  float front = 0.0f;
  bool have_front = false;
  const bool skip_blocks = opt.skip_empty && !occ.clear_blocks.empty();
  // The step to grid sample t from the one before, whose values are front_value and value,
  // composited; false once the ray is opaque.
  const auto composite = [&](float t, float front_value, float value) {
    const float u_front = (front_value - v.tf_lo) * inv_range, u_back = (value - v.tf_lo) * inv_range;
    if (style.clear_segment(u_front, u_back)) return true;
    const glm::vec4 c = style.segment(u_front, u_back);
    if (!(c.a > 0.0f)) return true;
    const glm::vec3 p = o + d * t;
    const glm::vec3 q = p - d * (dt * (1.0f - style.segment_centre(u_front, u_back)));
    glm::vec3 n = -(normal_map * gradient(v, q));  // towards lower values: out of the material
    const float len = glm::length(n);
    glm::vec3 rgb;
    if (len > 1e-12f) {
      n /= len;
      if (glm::dot(n, view) > 0.0f) n = -n;  // face the viewer
      const float ndl = std::max(0.0f, glm::dot(n, light));
      rgb = glm::vec3(c) * (ambient + diffuse * ndl);  // c is premultiplied: the step's colour
      if (specular && ndl > 0.0f)
        rgb += glm::vec3(c.a * opt.specular * diffuse * specular_power(std::max(0.0f, glm::dot(n, half))));
    } else {
      rgb = glm::vec3(c) * (ambient + diffuse);
    }
    acc += (1.0f - acc.a) * glm::vec4(rgb, c.a);
    return acc.a < termination;
  };
  // The step from the grid sample before t to t; false once the ray is opaque.
  const auto step = [&](float t) {
    const glm::vec3 p = o + d * t;
    const Cell cell = cell_at(v, p);
    if (skip_blocks && occ.block_clear(block_index(v, glm::ivec3(cell.i, cell.j, cell.k) / kStepBlock))) {
      // Transparent whatever its front: the block's range covers it.
      have_front = false;
      return true;
    }
    ++taken;
    const float value = trilinear(v, cell);
    if (!have_front) front = trilinear(v, p - d * dt);
    const float front_value = front;
    front = value;
    have_front = true;
    return composite(t, front_value, value);
  };
  if (!opt.skip_empty) {
    for (; t_of(kf) <= t1; kf += 1.0f)
      if (!step(t_of(kf))) break;
  } else if (t_of(kf) <= t1) {
    StepScanInput scan;
    // The scan's gathers index in 32 bits.
    const bool vector = step_scan_available() && v.values.size() + size_t(v.dims.x) * size_t(v.dims.y) +
                                                         size_t(v.dims.x) + 2 < size_t(INT32_MAX);
    // The scan takes over after this many clear steps in a row: right after a surface,
    // steps with opacity come close together and a scan of eight would mostly be wasted.
    constexpr int kScanAfter = 4;
    if (vector) {
      scan.values = v.values.data();
      scan.dims = v.dims;
      scan.clear_blocks = skip_blocks ? occ.clear_blocks.data() : nullptr;
      scan.step_blocks = v.step_blocks;
      scan.next_opaque_bin = style.next_opaque_bins();
      scan.tf_lo = v.tf_lo;
      scan.inv_range = inv_range;
      scan.o = o;
      scan.d = d;
      scan.g0 = g0;
      scan.dt = dt;
    }
    // Brick to brick: each brick's samples are the grid samples between its entry and
    // exit; an empty brick's are jumped over. Inside an occupied brick the clear steps are
    // passed over eight at a time, and after a step with opacity the march goes on one
    // step at a time until the next clear one (surfaces come in runs of such steps).
    int clear_run = kScanAfter;  // consecutive clear steps taken one at a time
    const float t_last = std::nextafter(t1, kInf);
    walk_grid(o, d, t_of(kf), kBrickSize, v.bricks, [&](const glm::ivec3& b, float t_exit) {
      const float t_end = std::min(t_exit, t_last);  // the brick's samples are at t < t_end
      if (!occ.occupied[brick_index(v, b.x, b.y, b.z)]) {
        kf = std::max(kf, std::ceil((t_exit - g0) / dt - 0.5f));
        have_front = false;
      } else if (!vector) {
        for (float t = t_of(kf); t < t_end; kf += 1.0f, t = t_of(kf))
          if (!step(t)) return false;
      } else {
        while (t_of(kf) < t_end) {
          if (clear_run < kScanAfter) {
            const float before = acc.a;
            if (!step(t_of(kf))) return false;
            kf += 1.0f;
            clear_run = acc.a == before ? clear_run + 1 : 0;
            continue;
          }
          int n = 1;
          while (n < 8 && t_of(kf + float(n)) < t_end) ++n;
          const StepScan r = scan_steps_avx2(scan, kf, n, front, have_front);
          taken += uint64_t(r.taken);
          if (r.lane == n) {
            kf += float(n);
            front = r.last;
            have_front = r.last_known;
            continue;
          }
          kf += float(r.lane);
          front = r.back;
          have_front = true;
          if (!composite(t_of(kf), r.front, r.back)) return false;
          kf += 1.0f;
          clear_run = 0;
        }
      }
      return t_of(kf) <= t1;
    });
  }
  if (samples) *samples += taken;
  return acc;
}

float sample_volume(const VolumeData& v, const glm::vec3& p) { return trilinear(v, p); }
glm::vec3 volume_gradient(const VolumeData& v, const glm::vec3& p) { return gradient(v, p); }

bool volume_lanes(const TraceContext& ctx, const int* valid, const RTCRayHit16& rh, glm::vec4* vol) {
  const std::shared_ptr<const VolumeData>& volume = ctx.scene.data().volume;
  if (!volume) return false;
  const VolumeStyle& style = volume_style_of(ctx.shading);
  const VolumeOccupancy& occ = style.occupancy(volume);
  for (int i = 0; i < 16; ++i) {
    vol[i] = glm::vec4(0.0f);
    if (!valid[i] || !occ.any) continue;
    const glm::vec3 o(rh.ray.org_x[i], rh.ray.org_y[i], rh.ray.org_z[i]);
    const glm::vec3 d(rh.ray.dir_x[i], rh.ray.dir_y[i], rh.ray.dir_z[i]);
    const float t_hit = rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID ? kInf : rh.ray.tfar[i];
    vol[i] = march_volume(*volume, style, occ, o, d, 0.0f, t_hit, ctx.light, ctx.shading);
  }
  return true;
}

}  // namespace hardline
