#pragma once
// Scene-linear -> display (sRGB) through OpenColorIO, from the config shipped in the repo.
#include <cstdint>
#include <memory>
#include <string>

#include "common/image.h"

namespace hardline {

class DisplayTransform {
 public:
  // Uses the config compiled into the binary (kernels/color/hardline.ocio).
  DisplayTransform();
  // Uses an OCIO config from a file; throws std::runtime_error with OCIO's message.
  explicit DisplayTransform(const std::string& config_path);
  ~DisplayTransform();
  DisplayTransform(DisplayTransform&&) noexcept;
  DisplayTransform& operator=(DisplayTransform&&) noexcept;

  // Applies the display view to scene-linear RGB and quantizes to 8-bit code values.
  ImageRGB8 to_display(const ImageRGBf& linear) const;
  // The same for `rows` rows of `width` RGB pixels, on the calling thread: for a stage that
  // has a row hot in cache (the reconstruction, as it finishes each one).
  void to_display_rows(const float* linear, int width, int rows, uint8_t* out) const;
  // One row of which the pixels with `mask[x] == value` all hold `known` (a frame's
  // background): those get its code by a pattern fill, not a lookup each, and the runs in
  // between go through to_display_rows. Same codes; most of a mesh frame is background.
  void to_display_row_known(const float* linear, int width, const uint8_t* mask, uint8_t value, const float known[3],
                            uint8_t* out) const;
  // Applies the display view to one linear value per channel (for tests and palettes).
  void apply(float rgb[3]) const;

  std::string description() const;
  // True when the config is a per-channel monotone curve and the exact baked table is used.
  bool baked() const;  // e.g. "scene_linear -> sRGB / display (OCIO 2.1)"

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The text of the built-in config, for writing it out or inspecting it.
const char* builtin_ocio_config();

}  // namespace hardline
