#include "color/baked_codes.h"

#include <cstring>

#include <immintrin.h>

namespace hardline {

void baked_codes_scalar(const uint32_t* table, const float* src, uint8_t* dst, size_t n) {
  for (size_t i = 0; i < n; ++i) dst[i] = baked_code(table, src[i]);
}

bool baked_codes_avx2_available() {
  static const bool available = __builtin_cpu_supports("avx2");
  return available;
}

__attribute__((target("avx2"))) void baked_codes_avx2(const uint32_t* table, const float* src, uint8_t* dst,
                                                      size_t n) {
  const __m256i inf = _mm256_set1_epi32(0x7F800000), flt_max = _mm256_set1_epi32(0x7F7FFFFF);
  const __m256i low16 = _mm256_set1_epi32(0xFFFF), low17 = _mm256_set1_epi32(0x1FFFF), one = _mm256_set1_epi32(1);
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + i));
    // The scalar sanitize: bits >= inf (unsigned) become FLT_MAX for +inf, 0 otherwise.
    const __m256i special = _mm256_cmpeq_epi32(_mm256_max_epu32(b, inf), b);
    const __m256i replacement = _mm256_and_si256(_mm256_cmpeq_epi32(b, inf), flt_max);
    b = _mm256_blendv_epi8(b, replacement, special);
    const __m256i e = _mm256_i32gather_epi32(reinterpret_cast<const int*>(table), _mm256_srli_epi32(b, 16), 4);
    // (b & 0xFFFF) >= (e & 0x1FFFF); both below 2^17, so a signed compare is exact.
    const __m256i below = _mm256_cmpgt_epi32(_mm256_and_si256(e, low17), _mm256_and_si256(b, low16));
    const __m256i code = _mm256_add_epi32(_mm256_srli_epi32(e, 24), _mm256_andnot_si256(below, one));
    // Eight 32-bit codes (each < 256) to eight bytes: packs work per 128-bit lane.
    const __m256i words = _mm256_packus_epi32(code, code);
    const __m256i bytes = _mm256_packus_epi16(words, words);
    const uint32_t lo = uint32_t(_mm_cvtsi128_si32(_mm256_castsi256_si128(bytes)));
    const uint32_t hi = uint32_t(_mm_cvtsi128_si32(_mm256_extracti128_si256(bytes, 1)));
    std::memcpy(dst + i, &lo, 4);
    std::memcpy(dst + i + 4, &hi, 4);
  }
  baked_codes_scalar(table, src + i, dst + i, n - i);
}

void baked_codes(const uint32_t* table, const float* src, uint8_t* dst, size_t n) {
  if (baked_codes_avx2_available()) baked_codes_avx2(table, src, dst, n);
  else baked_codes_scalar(table, src, dst, n);
}

}  // namespace hardline
