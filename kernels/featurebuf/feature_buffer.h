#pragma once
// The feature buffer (paper §4.1-4.2): per pixel, background (no ray) / primary feature
// (contours and silhouettes) / secondary feature (p_feat from the priority table) /
// homogeneous object area (p_feat 0), with a linear falloff around the lines. It may be
// computed at a lower resolution than the frame and is looked up per frame pixel.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "common/image.h"
#include "features/feature_lines.h"
#include "features/visibility.h"
#include "trace/camera.h"

namespace hardline {

// p_feat per line type; 0 switches a type off. Defaults from paper §6: contours and
// silhouettes are strong features, the others medium.
struct FeaturePriorities {
  std::array<float, kFeatureTypeCount> p{{1.0f, 1.0f, 0.5f, 0.5f, 0.6f, 0.5f}};
  float of(FeatureType t) const { return p[size_t(t)]; }
  FeatureTypeMask enabled() const;
};

// "contours=1,ridges=0.6,valleys=0" (names as in parse_feature_types; values in [0, 1]);
// types not named keep their value from `base`. Throws FeatureError.
FeaturePriorities parse_feature_priorities(const std::string& text, const FeaturePriorities& base = {});

enum class PixelClass : uint8_t { Background, Primary, Secondary, Homogeneous };

struct FeatureBufferOptions {
  int scale = 2;              // the buffer is frame / scale on each side
  float falloff_px = 6.0f;    // p_feat falls linearly to 0 this far from a line (frame pixels)
  int coverage_dilation = 1;  // buffer pixels of object grown into background, for safety at edges
};

struct FeatureBuffer {
  int width = 0, height = 0;         // buffer resolution
  int frame_width = 0, frame_height = 0;
  int scale = 1;
  std::vector<float> p_feat;         // per buffer pixel, in [0, 1]; -1: background
  std::vector<uint8_t> primary;      // 1 where a primary line lies within the pixel's falloff peak

  PixelClass classify(int bx, int by) const;
  // p_feat for a frame pixel (nearest buffer pixel).
  float at_frame(int x, int y) const {
    const int bx = std::min(x / scale, width - 1), by = std::min(y / scale, height - 1);
    return p_feat[size_t(by) * size_t(width) + size_t(bx)];
  }
  // The lookup of at_frame a row at a time: per frame column its buffer column, and the
  // buffer row of frame row y.
  std::vector<int> frame_columns() const;
  const float* frame_row(int y) const { return &p_feat[size_t(std::min(y / scale, height - 1)) * size_t(width)]; }
  // Per frame pixel p_feat, frame_width x frame_height (the ray queue reads the buffer itself).
  std::vector<float> frame_p_feat() const;
};

// `coverage` is a depth buffer at the feature buffer's resolution (cast_depth_buffer with
// frame size / scale); `visible` are the lines the camera sees.
FeatureBuffer build_feature_buffer(const DepthBuffer& coverage, const Camera& camera, const FeatureLines& visible,
                                   const FeaturePriorities& priorities, int frame_width, int frame_height,
                                   const FeatureBufferOptions& options = {});

// The paper's encoding, for a person to look at: red background, black primary features,
// grey secondary features (darker = higher p_feat), white homogeneous areas.
ImageRGB8 feature_buffer_image(const FeatureBuffer& buffer);

}  // namespace hardline
