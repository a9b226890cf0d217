#pragma once
// The traced samples of one frame, as the reconstruction reads them.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "common/image.h"
#include "reuse/surface_sample.h"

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
  // before): the next reset with the same colour skips pixels that stay background, and the
  // display fills their code once for all. Whoever sets a pixel Background by hand (set())
  // must give it this colour, or leave this NaN.
  float background[3] = {std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f};

  // Sample reuse (reuse/reproject.h), both empty when the session keeps none: per pixel, the
  // surface its sample shows (meaningful where the state is Traced and the surface is
  // reusable), and 1 where that sample came from an earlier frame, not from this view's rays.
  std::vector<SurfaceSample> surfaces;
  std::vector<uint8_t> reused;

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
  bool keeps_surfaces() const { return !surfaces.empty(); }
  void keep_surfaces() {
    surfaces.resize(state.size());
    reused.resize(state.size(), 0);
  }
  // The Traced states, eight at a time: a frame counts them between its trace's stop and
  // the reconstruction, where std::count's byte loop took 0.33 ms at 1024x768.
  size_t traced_count() const {
    static_assert(uint8_t(SampleState::Traced) == 1 && uint8_t(SampleState::Background) == 2);
    return count_ones(reinterpret_cast<const uint8_t*>(state.data()), state.size());
  }
  // The samples that came from an earlier frame (0 without reuse).
  size_t reused_count() const { return count_ones(reused.data(), reused.size()); }

  // Of eight bytes each 0, 1 or 2 (states, or reused flags), 1 in the lanes holding 1.
  static uint64_t ones_of(uint64_t w) { return w & ~(w >> 1) & 0x0101010101010101ull; }
  // The bytes of value 1 in s[0, n) whose others are 0 or 2, eight at a time.
  static size_t count_ones(const uint8_t* s, size_t n) {
    const size_t words = n / 8;
    size_t count = 0;
    for (size_t i = 0; i < words;) {
      uint64_t lanes = 0;  // per byte lane, up to 255 words' ones
      for (const size_t end = std::min(words, i + 255); i < end; ++i) {
        uint64_t w;
        std::memcpy(&w, s + i * 8, 8);
        lanes += ones_of(w);
      }
      for (int b = 0; b < 8; ++b) count += size_t((lanes >> (8 * b)) & 0xFF);
    }
    for (size_t i = words * 8; i < n; ++i) count += s[i] == 1 ? 1 : 0;
    return count;
  }
};

}  // namespace hardline
