#pragma once
// The frame loop of the baked display table (display_transform.cpp): 8-bit codes for a run
// of scene-linear floats through one packed table (bin = float bits >> 16; entry = low code
// << 24 | the threshold's low 16 bits, 0x10000 when none). NaN and negatives give the code
// of 0, +inf that of FLT_MAX. A scalar loop, and where the CPU has AVX2 one that looks up
// eight values per gather; both give the same codes.
#include <cstddef>
#include <cstdint>

namespace hardline {

void baked_codes_scalar(const uint32_t* table, const float* src, uint8_t* dst, size_t n);
bool baked_codes_avx2_available();
void baked_codes_avx2(const uint32_t* table, const float* src, uint8_t* dst, size_t n);  // where available
// The AVX2 loop where available, else the scalar one.
void baked_codes(const uint32_t* table, const float* src, uint8_t* dst, size_t n);

}  // namespace hardline
