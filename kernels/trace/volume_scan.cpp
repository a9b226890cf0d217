#include "trace/volume_scan.h"

#include <immintrin.h>

#include "trace/volume_render.h"

namespace hardline {

bool step_scan_available() {
  static const bool available = __builtin_cpu_supports("avx2");
  return available;
}

namespace {

struct CellsAvx2 {
  __m256i index;  // low corner's sample index
  __m256i i, j, k;
  __m256 fx, fy, fz;
};

// cell_at of volume_render.cpp, eight points at once (p is finite).
__attribute__((target("avx2"))) inline CellsAvx2 cells_avx2(const StepScanInput& in, __m256 px, __m256 py,
                                                             __m256 pz) {
  const __m256 zero = _mm256_setzero_ps();
  px = _mm256_min_ps(_mm256_max_ps(px, zero), _mm256_set1_ps(float(in.dims.x - 1)));
  py = _mm256_min_ps(_mm256_max_ps(py, zero), _mm256_set1_ps(float(in.dims.y - 1)));
  pz = _mm256_min_ps(_mm256_max_ps(pz, zero), _mm256_set1_ps(float(in.dims.z - 1)));
  CellsAvx2 c;
  c.i = _mm256_min_epi32(_mm256_cvttps_epi32(px), _mm256_set1_epi32(in.dims.x - 2));
  c.j = _mm256_min_epi32(_mm256_cvttps_epi32(py), _mm256_set1_epi32(in.dims.y - 2));
  c.k = _mm256_min_epi32(_mm256_cvttps_epi32(pz), _mm256_set1_epi32(in.dims.z - 2));
  c.fx = _mm256_sub_ps(px, _mm256_cvtepi32_ps(c.i));
  c.fy = _mm256_sub_ps(py, _mm256_cvtepi32_ps(c.j));
  c.fz = _mm256_sub_ps(pz, _mm256_cvtepi32_ps(c.k));
  const __m256i row = _mm256_add_epi32(_mm256_mullo_epi32(c.k, _mm256_set1_epi32(in.dims.y)), c.j);
  c.index = _mm256_add_epi32(_mm256_mullo_epi32(row, _mm256_set1_epi32(in.dims.x)), c.i);
  return c;
}

__attribute__((target("avx2"))) inline __m256 gather_at(const StepScanInput& in, const CellsAvx2& c, int offset) {
  return _mm256_i32gather_ps(in.values, _mm256_add_epi32(c.index, _mm256_set1_epi32(offset)), 4);
}

__attribute__((target("avx2"))) inline __m256 lerp_avx2(__m256 a, __m256 b, __m256 f) {
  return _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), f));
}

// trilinear of volume_render.cpp, in the same order of operations.
__attribute__((target("avx2"))) inline __m256 trilinear_avx2(const StepScanInput& in, const CellsAvx2& c) {
  const int sy = in.dims.x, sz = in.dims.x * in.dims.y;
  const __m256 c00 = lerp_avx2(gather_at(in, c, 0), gather_at(in, c, 1), c.fx);
  const __m256 c10 = lerp_avx2(gather_at(in, c, sy), gather_at(in, c, sy + 1), c.fx);
  const __m256 c01 = lerp_avx2(gather_at(in, c, sz), gather_at(in, c, sz + 1), c.fx);
  const __m256 c11 = lerp_avx2(gather_at(in, c, sz + sy), gather_at(in, c, sz + sy + 1), c.fx);
  return lerp_avx2(lerp_avx2(c00, c10, c.fy), lerp_avx2(c01, c11, c.fy), c.fz);
}

}  // namespace

__attribute__((target("avx2"))) StepScan scan_steps_avx2(const StepScanInput& in, float kf, int n, float front,
                                                         bool have_front) {
  StepScan out;
  const __m256 lanes = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 t = _mm256_add_ps(_mm256_set1_ps(in.g0),
                                 _mm256_mul_ps(_mm256_add_ps(_mm256_add_ps(_mm256_set1_ps(kf), lanes), _mm256_set1_ps(0.5f)),
                                               _mm256_set1_ps(in.dt)));
  const __m256 px = _mm256_add_ps(_mm256_set1_ps(in.o.x), _mm256_mul_ps(_mm256_set1_ps(in.d.x), t));
  const __m256 py = _mm256_add_ps(_mm256_set1_ps(in.o.y), _mm256_mul_ps(_mm256_set1_ps(in.d.y), t));
  const __m256 pz = _mm256_add_ps(_mm256_set1_ps(in.o.z), _mm256_mul_ps(_mm256_set1_ps(in.d.z), t));
  const CellsAvx2 c = cells_avx2(in, px, py, pz);
  const int active = (1 << n) - 1;
  int clear = 0;  // lanes in clear blocks: never composited, as in the scalar march
  if (in.clear_blocks) {
    // All n in clear blocks: nothing to read (bit b of the 64-bit words is bit b & 31 of
    // 32-bit word b >> 5, little-endian).
    const __m256i one = _mm256_set1_epi32(1);
    const __m256i by = _mm256_add_epi32(_mm256_mullo_epi32(_mm256_srli_epi32(c.k, 1), _mm256_set1_epi32(in.step_blocks.y)),
                                        _mm256_srli_epi32(c.j, 1));
    const __m256i block =
        _mm256_add_epi32(_mm256_mullo_epi32(by, _mm256_set1_epi32(in.step_blocks.x)), _mm256_srli_epi32(c.i, 1));
    const __m256i words =
        _mm256_i32gather_epi32(reinterpret_cast<const int*>(in.clear_blocks), _mm256_srli_epi32(block, 5), 4);
    const __m256i bits = _mm256_and_si256(_mm256_srlv_epi32(words, _mm256_and_si256(block, _mm256_set1_epi32(31))), one);
    clear = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(bits, one)));
    if ((clear & active) == active) {
      out.lane = n;
      return out;
    }
  }
  const __m256 value = trilinear_avx2(in, c);
  alignas(32) float values[8];
  _mm256_store_ps(values, value);
  if (!have_front) {  // sample kf's position less one step, as the scalar march reads it
    const float t0 = in.g0 + (kf + 0.5f) * in.dt;
    const glm::vec3 p = in.o + in.d * t0 - in.d * in.dt;
    const CellsAvx2 one = cells_avx2(in, _mm256_set1_ps(p.x), _mm256_set1_ps(p.y), _mm256_set1_ps(p.z));
    front = _mm256_cvtss_f32(trilinear_avx2(in, one));
  }
  // Each step's front is the sample before it.
  const __m256 fronts = _mm256_blend_ps(_mm256_permutevar8x32_ps(value, _mm256_setr_epi32(0, 0, 1, 2, 3, 4, 5, 6)),
                                        _mm256_set1_ps(front), 1);
  // VolumeStyle::clear_segment on eight steps.
  const __m256 top = _mm256_set1_ps(float(VolumeStyle::kPreintegrated - 1));
  const __m256 base = _mm256_set1_ps(in.tf_lo), scale = _mm256_set1_ps(in.inv_range);
  const __m256 uf = _mm256_mul_ps(_mm256_sub_ps(fronts, base), scale);
  const __m256 ub = _mm256_mul_ps(_mm256_sub_ps(value, base), scale);
  const __m256 lo = _mm256_mul_ps(_mm256_min_ps(uf, ub), top), hi = _mm256_mul_ps(_mm256_max_ps(uf, ub), top);
  const __m256 zero = _mm256_setzero_ps();
  const __m256i i = _mm256_cvttps_epi32(_mm256_min_ps(_mm256_max_ps(lo, zero), top));
  __m256i j = _mm256_add_epi32(_mm256_cvttps_epi32(_mm256_min_ps(_mm256_max_ps(hi, zero), top)), _mm256_set1_epi32(1));
  j = _mm256_min_epi32(j, _mm256_set1_epi32(VolumeStyle::kPreintegrated - 1));
  j = _mm256_andnot_si256(_mm256_castps_si256(_mm256_cmp_ps(hi, zero, _CMP_LE_OQ)), j);
  const __m256i next = _mm256_i32gather_epi32(in.next_opaque_bin, i, 4);
  const int opaque = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(j, next))) |
                     _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(j, next)));
  out.taken = n;
  const int hit = opaque & active & ~clear;
  if (!hit) {
    out.lane = n;
    out.last = values[n - 1];
    out.last_known = true;
    return out;
  }
  out.lane = __builtin_ctz(unsigned(hit));
  out.back = values[out.lane];
  out.front = out.lane == 0 ? front : values[out.lane - 1];
  out.taken = out.lane + 1;
  return out;
}

}  // namespace hardline
