// The baked per-channel display table must give exactly the codes of the OCIO path.
#include <cfloat>
#include <cmath>
#include <iterator>
#include <limits>
#include <cstring>
#include <random>
#include <vector>
#include <algorithm>

#include <gtest/gtest.h>

#include "color/baked_codes.h"
#include "color/display_transform.h"

namespace hardline {
namespace {

uint8_t exact(const DisplayTransform& d, float v, int c) {
  float rgb[3] = {v, v, v};
  d.apply(rgb);
  const float x = std::isnan(rgb[c]) ? 0.0f : std::clamp(rgb[c], 0.0f, 1.0f);
  return uint8_t(int(x * 255.0f + 0.5f));  // NaN (and -NaN) display as 0, as to_display sanitises them
}

TEST(DisplayBaked, BuiltinConfigIsBakedAndExactEverywhere) {
  const DisplayTransform d;
  ASSERT_TRUE(d.baked()) << d.description();
  std::mt19937 rng(17);
  ImageRGBf img(512, 256);
  for (size_t i = 0; i < img.rgb.size(); ++i) {
    const uint32_t kind = rng() % 4;
    if (kind == 0) {
      img.rgb[i] = std::uniform_real_distribution<float>(0.0f, 1.2f)(rng);
    } else if (kind == 1) {
      img.rgb[i] = std::uniform_real_distribution<float>(0.0f, 0.01f)(rng);  // the linear toe
    } else {
      uint32_t bits = rng() % 0x3F900000u;  // any positive float up to ~1.1
      std::memcpy(&img.rgb[i], &bits, 4);
    }
  }
  // The special values the frame loop sanitises on the float bits.
  const float special[] = {-0.5f, 1e30f, std::numeric_limits<float>::quiet_NaN(), -std::numeric_limits<float>::quiet_NaN(),
                           std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(), -0.0f, 0.0f,
                           FLT_MAX, -FLT_MAX, std::numeric_limits<float>::denorm_min(), 1.0f, 1.0000001f};
  for (size_t k = 0; k < std::size(special); ++k)
    for (size_t c = 0; c < 3; ++c) img.rgb[k * 3 + c] = special[k];
  const ImageRGB8 out = d.to_display(img);
  for (size_t i = 0; i < img.rgb.size(); ++i)
    ASSERT_EQ(out.rgb[i], exact(d, img.rgb[i], int(i % 3))) << "value " << img.rgb[i];
}

// The AVX2 loop gives the scalar loop's codes on any table and any float bits (NaN, inf,
// negatives, denormals), for every tail length.
TEST(DisplayBaked, TheAvx2LoopGivesTheScalarCodes) {
  if (!baked_codes_avx2_available()) GTEST_SKIP() << "this CPU has no AVX2: only the scalar loop runs here";
  std::mt19937 rng(23);
  std::vector<uint32_t> table(1u << 15);
  for (uint32_t& e : table) e = (rng() % 255u) << 24 | (rng() % 3 == 0 ? 0x10000u : rng() % 0x10000u);
  std::vector<float> values(4099);
  for (float& v : values) {
    const uint32_t bits = rng();
    std::memcpy(&v, &bits, 4);
  }
  const float special[] = {-0.5f, 1e30f, std::numeric_limits<float>::quiet_NaN(), -std::numeric_limits<float>::quiet_NaN(),
                           std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(), -0.0f, 0.0f,
                           FLT_MAX, -FLT_MAX, std::numeric_limits<float>::denorm_min(), 1.0f, 1.0000001f};
  std::copy(std::begin(special), std::end(special), values.begin() + 5);
  for (size_t n : {values.size(), size_t(7), size_t(8), size_t(9), size_t(0)}) {
    std::vector<uint8_t> scalar(n), avx2(n);
    baked_codes_scalar(table.data(), values.data(), scalar.data(), n);
    baked_codes_avx2(table.data(), values.data(), avx2.data(), n);
    EXPECT_EQ(scalar, avx2) << n << " values";
  }
}

}  // namespace
}  // namespace hardline
