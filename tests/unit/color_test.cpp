// DisplayTransform: the shipped OCIO config must give the sRGB curve's code values exactly.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>
#include <limits>
#include <string>

#include "color/display_transform.h"
#include "test_support.h"

namespace hardline {
namespace {

// IEC 61966-2-1 encoding in double precision: the reference the OCIO config must match.
double srgb_encode(double linear) {
  if (linear <= 0.0) return 0.0;
  if (linear >= 1.0) return 1.0;
  return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
}

int srgb_code(double linear) { return int(std::floor(srgb_encode(linear) * 255.0 + 0.5)); }

// A one-row image of grey pixels, one per value.
ImageRGBf grey_row(const std::vector<float>& values) {
  ImageRGBf img(int(values.size()), 1);
  for (size_t i = 0; i < values.size(); ++i)
    for (int c = 0; c < 3; ++c) img.pixel(int(i), 0)[c] = values[i];
  return img;
}

TEST(DisplayTransform, BuiltinConfigLoads) {
  EXPECT_NE(std::string(builtin_ocio_config()).find("ocio_profile_version: 2"), std::string::npos);
  DisplayTransform dt;
  const std::string d = dt.description();
  EXPECT_NE(d.find("scene_linear"), std::string::npos) << d;
  EXPECT_NE(d.find("sRGB"), std::string::npos) << d;
  EXPECT_NE(d.find("Standard"), std::string::npos) << d;
}

TEST(DisplayTransform, AnchorCodes) {
  DisplayTransform dt;
  const ImageRGB8 out = dt.to_display(grey_row({0.0f, 1.0f, 0.18f, 0.5f, 0.01f}));
  EXPECT_EQ(out.pixel(0, 0)[0], 0);
  EXPECT_EQ(out.pixel(1, 0)[0], 255);
  EXPECT_EQ(out.pixel(2, 0)[0], 118);  // 0.4614 * 255 = 117.66
  EXPECT_EQ(out.pixel(3, 0)[0], 188);  // 0.7354 * 255 = 187.52
  EXPECT_EQ(out.pixel(4, 0)[0], 25);   // 0.0998 * 255 = 25.45
}

TEST(DisplayTransform, MatchesSrgbFormula) {
  DisplayTransform dt;
  // Both sides of the 0.0031308 breakpoint, mid-tones and highlights.
  const std::vector<float> values = {0.0001f, 0.001f, 0.002f, 0.0031308f, 0.004f, 0.01f, 0.02f, 0.05f,
                                     0.1f,    0.18f,  0.25f,  0.33f,      0.5f,   0.66f, 0.8f,  0.9f,
                                     0.95f,   0.99f,  1.0f};
  const ImageRGB8 out = dt.to_display(grey_row(values));
  for (size_t i = 0; i < values.size(); ++i) {
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(int(out.pixel(int(i), 0)[c]), srgb_code(values[i]), 1) << "linear " << values[i];
  }
}

TEST(DisplayTransform, ApplyGivesSrgbValue) {
  DisplayTransform dt;
  float rgb[3] = {0.18f, 0.001f, 0.5f};
  dt.apply(rgb);
  EXPECT_NEAR(rgb[0], 0.4614, 1e-4);
  EXPECT_NEAR(rgb[1], srgb_encode(0.001), 1e-5);  // linear segment: 12.92 * x
  EXPECT_NEAR(rgb[2], srgb_encode(0.5), 1e-4);
}

TEST(DisplayTransform, ChannelsAreIndependent) {
  DisplayTransform dt;
  ImageRGBf img(1, 1);
  img.pixel(0, 0)[0] = 0.18f, img.pixel(0, 0)[1] = 0.5f, img.pixel(0, 0)[2] = 1.0f;
  const ImageRGB8 out = dt.to_display(img);
  EXPECT_EQ(out.pixel(0, 0)[0], 118);
  EXPECT_EQ(out.pixel(0, 0)[1], 188);
  EXPECT_EQ(out.pixel(0, 0)[2], 255);
}

TEST(DisplayTransform, MonotoneOverRamp) {
  DisplayTransform dt;
  std::vector<float> ramp(4096);
  for (size_t i = 0; i < ramp.size(); ++i) ramp[i] = 1.25f * float(i) / float(ramp.size() - 1);
  const ImageRGB8 out = dt.to_display(grey_row(ramp));
  EXPECT_EQ(out.pixel(0, 0)[0], 0);
  EXPECT_EQ(out.pixel(int(ramp.size()) - 1, 0)[0], 255);
  for (size_t i = 1; i < ramp.size(); ++i)
    ASSERT_LE(out.pixel(int(i) - 1, 0)[0], out.pixel(int(i), 0)[0]) << "at linear " << ramp[i];
}

TEST(DisplayTransform, AboveOneClipsAndNegativeIsBlack) {
  DisplayTransform dt;
  const ImageRGB8 out = dt.to_display(grey_row({1.0001f, 1.5f, 100.0f, 1e30f, -0.1f, -1e30f}));
  for (int i = 0; i < 4; ++i) EXPECT_EQ(out.pixel(i, 0)[0], 255) << i;
  for (int i = 4; i < 6; ++i) EXPECT_EQ(out.pixel(i, 0)[0], 0) << i;
  float rgb[3] = {2.0f, 50.0f, -1.0f};
  dt.apply(rgb);  // the Standard view clips, not only the quantizer
  EXPECT_FLOAT_EQ(rgb[0], 1.0f);
  EXPECT_FLOAT_EQ(rgb[1], 1.0f);
  EXPECT_FLOAT_EQ(rgb[2], 0.0f);
}

TEST(DisplayTransform, NonFiniteValuesHaveDefinedCodes) {
  DisplayTransform dt;
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const ImageRGB8 out = dt.to_display(grey_row({nan, inf, -inf, -nan}));
  EXPECT_EQ(out.pixel(0, 0)[0], 0);
  EXPECT_EQ(out.pixel(1, 0)[0], 255);
  EXPECT_EQ(out.pixel(2, 0)[0], 0);
  EXPECT_EQ(out.pixel(3, 0)[0], 0);
  float rgb[3] = {nan, inf, -inf};
  dt.apply(rgb);
  EXPECT_FLOAT_EQ(rgb[0], 0.0f);
  EXPECT_FLOAT_EQ(rgb[1], 1.0f);
  EXPECT_FLOAT_EQ(rgb[2], 0.0f);
}

TEST(DisplayTransform, LargeImageMatchesPerPixelApply) {
  // 1024x768 takes the parallel path; every pixel must equal the single-value route.
  DisplayTransform dt;
  ImageRGBf img(1024, 768);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      float* p = img.pixel(x, y);
      p[0] = float(x) / 1023.0f, p[1] = float(y) / 767.0f, p[2] = float((x * 7 + y * 13) % 997) / 800.0f;
    }
  const ImageRGB8 out = dt.to_display(img);
  ASSERT_EQ(out.width, 1024);
  ASSERT_EQ(out.height, 768);
  int mismatches = 0;
  for (int y = 0; y < img.height; y += 7)
    for (int x = 0; x < img.width; x += 5) {
      float rgb[3] = {img.pixel(x, y)[0], img.pixel(x, y)[1], img.pixel(x, y)[2]};
      dt.apply(rgb);
      for (int c = 0; c < 3; ++c)
        mismatches += int(out.pixel(x, y)[c]) != int(std::floor(rgb[c] * 255.0f + 0.5f));
    }
  EXPECT_EQ(mismatches, 0);
}

// A row whose masked pixels all hold one colour (a frame's background) gets the same codes
// as the plain row transform, for every run length and phase of the 16-pixel pattern fill,
// and writes nothing past the row.
TEST(DisplayTransform, KnownColourRunsGetTheSameCodesAsTheRowTransform) {
  DisplayTransform dt;
  const float known[3] = {0.05f, 0.2f, 0.7f};
  uint32_t seed = 7;
  auto next = [&] { return seed = seed * 1664525u + 1013904223u; };
  for (int width : {1, 7, 8, 15, 16, 17, 47, 48, 49, 333, 1024}) {
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<float> row(static_cast<size_t>(width) * 3);
      std::vector<uint8_t> mask(static_cast<size_t>(width));
      int x = 0;
      while (x < width) {  // alternating runs of random length, some starting either way
        const bool on = (next() >> 8) & 1;
        const int len = 1 + int((next() >> 8) % (trial < 10 ? 5 : 40));
        for (int k = x; k < std::min(width, x + len); ++k) {
          mask[size_t(k)] = on ? 2 : uint8_t((next() >> 8) % 2);  // 0 and 1 are "other"
          for (int c = 0; c < 3; ++c)
            row[size_t(k) * 3 + size_t(c)] = on ? known[c] : float((next() >> 8) % 1000) / 700.0f;
        }
        x += len;
      }
      std::vector<uint8_t> want(size_t(width) * 3), got(size_t(width) * 3 + 64, 0xAB);
      dt.to_display_rows(row.data(), width, 1, want.data());
      dt.to_display_row_known(row.data(), width, mask.data(), 2, known, got.data());
      ASSERT_TRUE(std::equal(want.begin(), want.end(), got.begin())) << "width " << width << " trial " << trial;
      for (size_t i = want.size(); i < got.size(); ++i) ASSERT_EQ(got[i], 0xAB) << "wrote past the row";
    }
  }
}

TEST(DisplayTransform, EmptyAndMismatchedImages) {
  DisplayTransform dt;
  const ImageRGB8 empty = dt.to_display(ImageRGBf());
  EXPECT_EQ(empty.width, 0);
  EXPECT_TRUE(empty.rgb.empty());
  ImageRGBf bad(4, 4);
  bad.rgb.resize(5);
  EXPECT_THROW(dt.to_display(bad), std::invalid_argument);
}

TEST(DisplayTransform, ConfigFromFileMatchesBuiltin) {
  test::ScratchDir dir("color");
  const std::string path = dir.file("hardline.ocio");
  test::write_text(path, builtin_ocio_config());
  DisplayTransform from_file(path);
  EXPECT_NE(from_file.description().find(path), std::string::npos);
  const ImageRGB8 out = from_file.to_display(grey_row({0.18f}));
  EXPECT_EQ(out.pixel(0, 0)[0], 118);
}

TEST(DisplayTransform, MissingConfigThrowsNamingPath) {
  const std::string path = "/nonexistent/hardline-no-such.ocio";
  try {
    DisplayTransform dt(path);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(DisplayTransform, MalformedConfigThrowsNamingPath) {
  test::ScratchDir dir("color");
  const std::string path = dir.file("broken.ocio");
  test::write_text(path, "ocio_profile_version: 2\nroles: [this is not\n");
  try {
    DisplayTransform dt(path);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(DisplayTransform, MovedToObjectWorks) {
  DisplayTransform a;
  DisplayTransform b(std::move(a));
  DisplayTransform c;
  c = std::move(b);
  EXPECT_EQ(c.to_display(grey_row({0.18f})).pixel(0, 0)[0], 118);
}

}  // namespace
}  // namespace hardline
