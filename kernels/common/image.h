#pragma once
// Plain image buffers passed between pipeline stages (docs/design.md "One frame, end to end").
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace hardline {

// Scene-linear RGB, row-major, top row first, 3 floats per pixel.
struct ImageRGBf {
  int width = 0;
  int height = 0;
  std::vector<float> rgb;

  ImageRGBf() = default;
  ImageRGBf(int w, int h) : width(w), height(h), rgb(size_t(w) * size_t(h) * 3, 0.0f) {}
  float* pixel(int x, int y) { return &rgb[(size_t(y) * size_t(width) + size_t(x)) * 3]; }
  const float* pixel(int x, int y) const { return &rgb[(size_t(y) * size_t(width) + size_t(x)) * 3]; }
};

// A stage's finished row: its index and width x 3 scene-linear floats, valid only during
// the call, handed over on the thread that finished it while the row is still in cache
// (for the display transform). Each row once, in no fixed order, from several threads at
// a time: a call touches only its own row.
using FinishedRow = std::function<void(int y, const float* rgb)>;

// Display-referred 8-bit RGB (sRGB code values), row-major, top row first.
struct ImageRGB8 {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;

  ImageRGB8() = default;
  ImageRGB8(int w, int h) : width(w), height(h), rgb(size_t(w) * size_t(h) * 3, 0) {}
  uint8_t* pixel(int x, int y) { return &rgb[(size_t(y) * size_t(width) + size_t(x)) * 3]; }
  const uint8_t* pixel(int x, int y) const { return &rgb[(size_t(y) * size_t(width) + size_t(x)) * 3]; }
};

}  // namespace hardline
