#pragma once
// The traced samples of one frame, as the reconstruction reads them.
#include <cstdint>
#include <limits>
#include <vector>

#include "common/image.h"

namespace hardline {

enum class SampleState : uint8_t {
  Missing = 0,     // not traced: to be reconstructed
  Traced = 1,      // a ray was traced; `values` holds its colour
  Background = 2,  // the feature buffer says background; `values` holds the background colour
};

struct SampleSet {
  ImageRGBf values;                 // valid where state != Missing
  std::vector<SampleState> state;   // row-major, values.width x values.height
  // The colour every Background pixel's value holds, once a reset has written it (NaN
  // before): the next reset with the same colour skips pixels that stay background.
  float background[3] = {std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f};

  SampleSet() = default;
  SampleSet(int width, int height)
      : values(width, height), state(size_t(width) * size_t(height), SampleState::Missing) {}
  int width() const { return values.width; }
  int height() const { return values.height; }
  SampleState at(int x, int y) const { return state[size_t(y) * size_t(values.width) + size_t(x)]; }
  void set(int x, int y, const float rgb[3], SampleState s) {
    float* p = values.pixel(x, y);
    p[0] = rgb[0]; p[1] = rgb[1]; p[2] = rgb[2];
    state[size_t(y) * size_t(values.width) + size_t(x)] = s;
  }
};

}  // namespace hardline
