// Codecs: PNG and EXR round-trip exactly, JPEG closely; every failure is an ImageError that says where.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>

#include "image/encode.h"
#include "test_support.h"

namespace hardline {
namespace {

ImageRGB8 random_rgb8(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> byte(0, 255);
  ImageRGB8 img(w, h);
  for (auto& v : img.rgb) v = uint8_t(byte(rng));
  return img;
}

// JPEG is for rendered frames: smooth shading with a little noise, not white noise.
ImageRGB8 shaded_rgb8(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-4, 4);
  ImageRGB8 img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = img.pixel(x, y);
      const int base[3] = {40 + 180 * x / w, 30 + 200 * y / h, 128 + int(100 * std::sin(0.2 * (x + y)))};
      for (int c = 0; c < 3; ++c) p[c] = uint8_t(std::clamp(base[c] + noise(rng), 0, 255));
    }
  return img;
}

double mean_abs_error(const ImageRGB8& a, const ImageRGB8& b) {
  double sum = 0;
  for (size_t i = 0; i < a.rgb.size(); ++i) sum += std::abs(int(a.rgb[i]) - int(b.rgb[i]));
  return sum / double(a.rgb.size());
}

std::vector<uint8_t> garbage_bytes() {
  std::vector<uint8_t> bytes(512);
  std::mt19937 rng(7);
  for (auto& b : bytes) b = uint8_t(rng());
  return bytes;
}

// Runs f and returns the ImageError's message, or fails the test.
template <typename F>
std::string image_error_of(F&& f) {
  try {
    f();
  } catch (const ImageError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected ImageError, got: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected ImageError, nothing was thrown";
  return "";
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

TEST(ImageFormat, ByExtensionCaseInsensitive) {
  EXPECT_EQ(image_format_from_path("a.png"), ImageFormat::Png);
  EXPECT_EQ(image_format_from_path("/x/y/A.PNG"), ImageFormat::Png);
  EXPECT_EQ(image_format_from_path("b.jpg"), ImageFormat::Jpeg);
  EXPECT_EQ(image_format_from_path("b.JPeG"), ImageFormat::Jpeg);
  EXPECT_EQ(image_format_from_path("dir.d/c.Exr"), ImageFormat::Exr);
}

TEST(ImageFormat, UnknownExtensionListsSupported) {
  for (const std::string path : {"frame.tiff", "frame", "frames.png/frame", "x.png.bak"}) {
    const std::string msg = image_error_of([&] { image_format_from_path(path); });
    EXPECT_TRUE(contains(msg, path)) << msg;
    EXPECT_TRUE(contains(msg, ".png") && contains(msg, ".jpg") && contains(msg, ".exr")) << msg;
  }
}

TEST(Png, RoundTripIsBitExact) {
  const ImageRGB8 img = random_rgb8(37, 23, 1234);
  const std::vector<uint8_t> bytes = encode_png(img);
  ASSERT_GE(bytes.size(), 8u);
  EXPECT_EQ(std::memcmp(bytes.data(), "\x89PNG\r\n\x1a\n", 8), 0);
  const ImageRGB8 back = decode_png(bytes);
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 23);
  EXPECT_EQ(back.rgb, img.rgb);
}

// Strips deflated apart and joined must still be one valid zlib stream: every split, sizes
// that do not divide into strips, flat areas (long runs) and noise, to the exact pixel.
TEST(Png, StripsJoinIntoOneStreamForEverySplit) {
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {5, 64}, {97, 131}, {256, 200}}) {
    ImageRGB8 img = random_rgb8(w, h, uint32_t(w * 31 + h));
    for (int y = 0; y < h / 2; ++y)  // the top half flat, as a frame's background is
      for (int x = 0; x < w; ++x) img.pixel(x, y)[0] = img.pixel(x, y)[1] = img.pixel(x, y)[2] = 40;
    for (const int strips : {0, 1, 2, 3, 7, 64}) {
      const ImageRGB8 back = decode_png(encode_png(img, strips));
      ASSERT_EQ(back.width, w);
      ASSERT_EQ(back.height, h);
      EXPECT_EQ(back.rgb, img.rgb) << w << "x" << h << " in " << strips << " strips";
    }
  }
  EXPECT_THROW(encode_png(random_rgb8(4, 4, 1), -1), ImageError);
}

TEST(Jpeg, Quality95RoundTripIsClose) {
  const ImageRGB8 img = shaded_rgb8(37, 23, 99);
  const std::vector<uint8_t> bytes = encode_jpeg(img, 95);
  ASSERT_GE(bytes.size(), 2u);
  EXPECT_EQ(bytes[0], 0xFF);
  EXPECT_EQ(bytes[1], 0xD8);
  const ImageRGB8 back = decode_jpeg(bytes);
  ASSERT_EQ(back.width, 37);
  ASSERT_EQ(back.height, 23);
  EXPECT_LT(mean_abs_error(img, back), 3.0);
}

TEST(Jpeg, StreamQualityKeepsSizeAndShrinks) {
  const ImageRGB8 img = shaded_rgb8(160, 90, 5);
  const std::vector<uint8_t> q85 = encode_jpeg(img, 85);
  const std::vector<uint8_t> q95 = encode_jpeg(img, 95);
  EXPECT_LT(q85.size(), q95.size());
  const ImageRGB8 back = decode_jpeg(q85);
  EXPECT_EQ(back.width, 160);
  EXPECT_EQ(back.height, 90);
  EXPECT_LT(mean_abs_error(img, back), 6.0);
}

// Strips joined by restart markers decode, in TurboJPEG and in OpenImageIO's libjpeg
// reader, to exactly the pixels of the one-piece stream: ragged sizes, both profiles, more
// strips than the restart markers' eight numbers.
TEST(Jpeg, StripsJoinedByRestartMarkersDecodeToTheOnePieceImage) {
  test::ScratchDir dir("jpeg_strips");
  for (const auto& [w, h] : {std::pair{333, 250}, {64, 48}, {1024, 161}}) {
    const ImageRGB8 img = shaded_rgb8(w, h, uint32_t(w + h));
    for (const int quality : {85, 95}) {
      const ImageRGB8 whole = decode_jpeg(encode_jpeg(img, quality, 1));
      for (const int strips : {2, 3, 11}) {
        const std::vector<uint8_t> joined = encode_jpeg(img, quality, strips);
        const ImageRGB8 back = decode_jpeg(joined);
        ASSERT_EQ(back.width, w);
        ASSERT_EQ(back.height, h);
        EXPECT_EQ(back.rgb, whole.rgb) << w << "x" << h << " q" << quality << ", " << strips << " strips";
        const std::string path = dir.file("joined.jpg");
        write_file(path, joined);
        EXPECT_EQ(read_image_rgb8(path).rgb, whole.rgb) << "OpenImageIO, " << w << "x" << h << " q" << quality;
      }
    }
  }
  EXPECT_THROW(encode_jpeg(shaded_rgb8(8, 8, 1), 85, -1), ImageError);
}

TEST(Jpeg, QualityOutOfRangeThrows) {
  const ImageRGB8 img = shaded_rgb8(8, 8, 1);
  EXPECT_THROW(encode_jpeg(img, 0), ImageError);
  EXPECT_THROW(encode_jpeg(img, 101), ImageError);
}

TEST(Exr, RoundTripIsBitExact) {
  test::ScratchDir dir("image");
  ImageRGBf img(37, 23);
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> mantissa(-1.0f, 1.0f);
  std::uniform_int_distribution<int> exponent(-30, 30);
  for (auto& v : img.rgb) v = std::ldexp(mantissa(rng), exponent(rng));
  img.rgb[0] = 0.18f;
  img.rgb[1] = 1e-40f;  // denormal
  img.rgb[2] = 65504.0f * 4.0f;  // beyond half range: FLOAT, not HALF
  const std::string path = dir.file("linear.exr");
  write_exr(path, img);
  const ImageRGBf back = read_exr(path);
  ASSERT_EQ(back.width, 37);
  ASSERT_EQ(back.height, 23);
  ASSERT_EQ(back.rgb.size(), img.rgb.size());
  EXPECT_EQ(std::memcmp(back.rgb.data(), img.rgb.data(), img.rgb.size() * sizeof(float)), 0);
}

TEST(Files, WriteAndReadPngAndJpeg) {
  test::ScratchDir dir("image");
  const ImageRGB8 noise = random_rgb8(37, 23, 77);
  write_image(dir.file("still.png"), noise);
  EXPECT_EQ(read_image_rgb8(dir.file("still.png")).rgb, noise.rgb);

  const ImageRGB8 shaded = shaded_rgb8(37, 23, 78);
  for (const std::string name : {"still.jpg", "STILL.JPEG"}) {
    write_image(dir.file(name), shaded);
    const ImageRGB8 back = read_image_rgb8(dir.file(name));
    ASSERT_EQ(back.width, 37) << name;
    ASSERT_EQ(back.height, 23) << name;
    EXPECT_LT(mean_abs_error(shaded, back), 3.0) << name;
  }
}

TEST(Files, WriteFileWritesBytes) {
  test::ScratchDir dir("image");
  const std::vector<uint8_t> bytes = garbage_bytes();
  write_file(dir.file("blob.bin"), bytes);
  std::ifstream in(dir.file("blob.bin"), std::ios::binary);
  std::vector<uint8_t> back((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(back, bytes);
}

TEST(Errors, GarbageBytesDoNotDecode) {
  EXPECT_THROW(decode_jpeg(garbage_bytes()), ImageError);
  EXPECT_THROW(decode_png(garbage_bytes()), ImageError);
  EXPECT_THROW(decode_jpeg({}), ImageError);
  EXPECT_THROW(decode_png({}), ImageError);
  // A PNG cut in half has the right signature but no complete image data.
  std::vector<uint8_t> png = encode_png(random_rgb8(37, 23, 3));
  png.resize(png.size() / 2);
  EXPECT_THROW(decode_png(png), ImageError);
}

TEST(Errors, MissingFileNamesPath) {
  test::ScratchDir dir("image");
  for (const std::string name : {"missing.png", "missing.jpg", "missing.exr"}) {
    const std::string path = dir.file(name);
    const std::string msg = image_error_of([&] {
      if (name.ends_with(".exr"))
        read_exr(path);
      else
        read_image_rgb8(path);
    });
    EXPECT_TRUE(contains(msg, path)) << msg;
  }
}

TEST(Errors, CorruptFileNamesPath) {
  test::ScratchDir dir("image");
  const std::string path = dir.file("corrupt.png");
  write_file(path, garbage_bytes());
  const std::string msg = image_error_of([&] { read_image_rgb8(path); });
  EXPECT_TRUE(contains(msg, path)) << msg;
}

TEST(Errors, WriteIntoMissingDirectoryThrows) {
  test::ScratchDir dir("image");
  const std::string base = dir.file("no-such-dir");
  const ImageRGB8 img = random_rgb8(4, 4, 1);
  for (const std::string name : {"/a.png", "/a.jpg"}) {
    const std::string msg = image_error_of([&] { write_image(base + name, img); });
    EXPECT_TRUE(contains(msg, base + name)) << msg;
  }
  const std::string exr = image_error_of([&] { write_exr(base + "/a.exr", ImageRGBf(4, 4)); });
  EXPECT_TRUE(contains(exr, base + "/a.exr")) << exr;
  const std::string raw = image_error_of([&] { write_file(base + "/a.bin", {1, 2, 3}); });
  EXPECT_TRUE(contains(raw, base + "/a.bin") && contains(raw, std::strerror(ENOENT))) << raw;
}

TEST(Errors, ExrIsNotForDisplayImages) {
  test::ScratchDir dir("image");
  const std::string msg = image_error_of([&] { write_image(dir.file("x.exr"), random_rgb8(4, 4, 1)); });
  EXPECT_TRUE(contains(msg, "write_exr")) << msg;
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.exr")));
}

TEST(Errors, EmptyOrMismatchedImagesThrow) {
  ImageRGB8 empty;
  ImageRGB8 zero_height(5, 0);
  ImageRGB8 short_buffer(5, 5);
  short_buffer.rgb.pop_back();
  for (const ImageRGB8* img : {&empty, &zero_height, &short_buffer}) {
    EXPECT_THROW(encode_jpeg(*img), ImageError);
    EXPECT_THROW(encode_png(*img), ImageError);
  }
  test::ScratchDir dir("image");
  EXPECT_THROW(write_exr(dir.file("e.exr"), ImageRGBf()), ImageError);
  ImageRGBf short_linear(3, 3);
  short_linear.rgb.resize(10);
  EXPECT_THROW(write_exr(dir.file("s.exr"), short_linear), ImageError);
}

}  // namespace
}  // namespace hardline
