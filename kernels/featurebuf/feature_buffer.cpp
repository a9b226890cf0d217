#include "featurebuf/feature_buffer.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <glm/geometric.hpp>

namespace hardline {

FeatureTypeMask FeaturePriorities::enabled() const {
  FeatureTypeMask m = 0;
  for (int t = 0; t < kFeatureTypeCount; ++t)
    if (p[size_t(t)] > 0.0f) m |= 1u << unsigned(t);
  return m;
}

FeaturePriorities parse_feature_priorities(const std::string& text, const FeaturePriorities& base) {
  FeaturePriorities out = base;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const size_t eq = item.find('=');
    if (eq == std::string::npos)
      throw FeatureError("--features: '" + item + "' should be TYPE=PRIORITY, e.g. contours=1");
    const FeatureTypeMask m = parse_feature_types(item.substr(0, eq));
    char* end = nullptr;
    const std::string value = item.substr(eq + 1);
    const float v = std::strtof(value.c_str(), &end);
    if (value.empty() || *end != '\0' || !std::isfinite(v) || v < 0.0f || v > 1.0f)
      throw FeatureError("--features: priority of '" + item.substr(0, eq) + "' must be a number in [0, 1], got '" +
                         value + "'");
    for (int t = 0; t < kFeatureTypeCount; ++t)
      if (m & (1u << unsigned(t))) out.p[size_t(t)] = v;
  }
  return out;
}

PixelClass FeatureBuffer::classify(int bx, int by) const {
  const size_t i = size_t(by) * size_t(width) + size_t(bx);
  if (p_feat[i] < 0.0f) return PixelClass::Background;
  if (primary[i]) return PixelClass::Primary;
  return p_feat[i] > 0.0f ? PixelClass::Secondary : PixelClass::Homogeneous;
}

std::vector<float> FeatureBuffer::frame_p_feat() const {
  std::vector<float> out(size_t(frame_width) * size_t(frame_height));
  for (int y = 0; y < frame_height; ++y) {
    const int by = std::min(y / scale, height - 1);
    const float* row = &p_feat[size_t(by) * size_t(width)];
    float* dst = &out[size_t(y) * size_t(frame_width)];
    for (int x = 0; x < frame_width; ++x) dst[x] = row[std::min(x / scale, width - 1)];
  }
  return out;
}

namespace {

// Max-blends p * strength * (1 - d / radius) into every pixel within `radius` of segment ab
// (buffer pixel units); marks pixels within half a pixel of a primary line.
void splat_segment(FeatureBuffer& fb, glm::vec2 a, glm::vec2 b, float pa, float pb, float radius, bool primary) {
  const int x0 = std::max(0, int(std::floor(std::min(a.x, b.x) - radius)));
  const int x1 = std::min(fb.width - 1, int(std::ceil(std::max(a.x, b.x) + radius)));
  const int y0 = std::max(0, int(std::floor(std::min(a.y, b.y) - radius)));
  const int y1 = std::min(fb.height - 1, int(std::ceil(std::max(a.y, b.y) + radius)));
  const glm::vec2 ab = b - a;
  const float len2 = glm::dot(ab, ab);
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const glm::vec2 p{float(x) + 0.5f, float(y) + 0.5f};
      const float t = len2 > 0.0f ? std::clamp(glm::dot(p - a, ab) / len2, 0.0f, 1.0f) : 0.0f;
      const float d = glm::length(p - (a + t * ab));
      if (d >= radius) continue;
      const size_t i = size_t(y) * size_t(fb.width) + size_t(x);
      if (fb.p_feat[i] < 0.0f) continue;  // background stays background
      const float v = (pa + (pb - pa) * t) * (1.0f - d / radius);
      fb.p_feat[i] = std::max(fb.p_feat[i], v);
      if (primary && d <= 0.75f) fb.primary[i] = 1;
    }
}

}  // namespace

FeatureBuffer build_feature_buffer(const DepthBuffer& coverage, const Camera& camera, const FeatureLines& visible,
                                   const FeaturePriorities& priorities, int frame_width, int frame_height,
                                   const FeatureBufferOptions& options) {
  if (options.scale < 1) throw FeatureError("feature buffer: scale must be >= 1");
  if (!(options.falloff_px > 0.0f)) throw FeatureError("feature buffer: falloff must be > 0 pixels");
  FeatureBuffer fb;
  fb.scale = options.scale;
  fb.frame_width = frame_width;
  fb.frame_height = frame_height;
  fb.width = coverage.width;
  fb.height = coverage.height;
  if (fb.width != (frame_width + options.scale - 1) / options.scale ||
      fb.height != (frame_height + options.scale - 1) / options.scale)
    throw FeatureError("feature buffer: coverage depth buffer is " + std::to_string(coverage.width) + "x" +
                       std::to_string(coverage.height) + ", expected frame size / scale rounded up");
  const size_t n = size_t(fb.width) * size_t(fb.height);
  fb.p_feat.assign(n, -1.0f);
  fb.primary.assign(n, 0);
  // Object coverage, grown by a few pixels so a low-resolution buffer never drops an edge.
  const int r = options.coverage_dilation;
  for (int y = 0; y < fb.height; ++y)
    for (int x = 0; x < fb.width; ++x) {
      bool object = false;
      for (int dy = -r; dy <= r && !object; ++dy)
        for (int dx = -r; dx <= r && !object; ++dx) {
          const int sx = x + dx, sy = y + dy;
          object = sx >= 0 && sy >= 0 && sx < fb.width && sy < fb.height && !coverage.background(sx, sy);
        }
      if (object) fb.p_feat[size_t(y) * size_t(fb.width) + size_t(x)] = 0.0f;
    }
  // Lines, projected at the buffer's resolution.
  const ScreenProjection proj(camera, fb.width, fb.height);
  const float radius = std::max(1.0f, options.falloff_px / float(options.scale));
  for (const LineSegment& s : visible.segments) {
    const float p = priorities.of(s.type);
    if (p <= 0.0f) continue;
    glm::vec2 a, b;
    float da, db;
    if (!proj.project(s.a, a, da) || !proj.project(s.b, b, db)) continue;
    const bool primary = s.type == FeatureType::Contour || s.type == FeatureType::Silhouette;
    splat_segment(fb, a, b, p * std::clamp(s.strength_a, 0.0f, 1.0f), p * std::clamp(s.strength_b, 0.0f, 1.0f),
                  radius, primary && p >= 1.0f);
  }
  return fb;
}

ImageRGB8 feature_buffer_image(const FeatureBuffer& fb) {
  ImageRGB8 img(fb.width, fb.height);
  for (int y = 0; y < fb.height; ++y)
    for (int x = 0; x < fb.width; ++x) {
      uint8_t* px = img.pixel(x, y);
      const float p = fb.p_feat[size_t(y) * size_t(fb.width) + size_t(x)];
      switch (fb.classify(x, y)) {
        case PixelClass::Background: px[0] = 255; px[1] = 0; px[2] = 0; break;
        case PixelClass::Primary: px[0] = px[1] = px[2] = 0; break;
        default: {
          const uint8_t v = uint8_t(std::lround(255.0f * (1.0f - std::clamp(p, 0.0f, 1.0f))));
          px[0] = px[1] = px[2] = v;
        }
      }
    }
  return img;
}

}  // namespace hardline
