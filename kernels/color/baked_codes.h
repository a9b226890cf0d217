#pragma once
// The frame loop of the baked display table (display_transform.cpp): 8-bit codes for a run
// of scene-linear floats through one packed table (bin = float bits >> 16; entry = low code
// << 24 | the threshold's low 16 bits, 0x10000 when none). NaN and negatives give the code
// of 0, +inf that of FLT_MAX. A scalar loop, and where the CPU has AVX2 one that looks up
// eight values per gather; both give the same codes.
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace hardline {

// One value's code.
inline uint8_t baked_code(const uint32_t* table, float v) {
  uint32_t b;
  std::memcpy(&b, &v, 4);
  // +inf is FLT_MAX; NaN and every negative (and -0) is 0, whose code the table's builder
  // checked to be theirs.
  if (b >= 0x7F800000u) b = b == 0x7F800000u ? 0x7F7FFFFFu : 0u;
  const uint32_t e = table[b >> 16];
  return uint8_t((e >> 24) + ((b & 0xFFFFu) >= (e & 0x1FFFFu) ? 1u : 0u));
}

void baked_codes_scalar(const uint32_t* table, const float* src, uint8_t* dst, size_t n);
bool baked_codes_avx2_available();
void baked_codes_avx2(const uint32_t* table, const float* src, uint8_t* dst, size_t n);  // where available
// The AVX2 loop where available, else the scalar one.
void baked_codes(const uint32_t* table, const float* src, uint8_t* dst, size_t n);

}  // namespace hardline
