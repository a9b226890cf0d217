#include "featurebuf/feature_buffer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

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

std::vector<int> FeatureBuffer::frame_columns() const {
  std::vector<int> column(static_cast<size_t>(std::max(0, frame_width)));
  for (int x = 0; x < frame_width; ++x) column[size_t(x)] = std::min(x / scale, width - 1);
  return column;
}

std::vector<float> FeatureBuffer::frame_p_feat() const {
  std::vector<float> out(size_t(frame_width) * size_t(frame_height));
  if (out.empty()) return out;
  const std::vector<int> column = frame_columns();
  tbb::parallel_for(tbb::blocked_range<int>(0, frame_height, 32), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y < r.end(); ++y) {
      const float* row = frame_row(y);
      float* dst = &out[size_t(y) * size_t(frame_width)];
      if (y > r.begin() && frame_row(y - 1) == row) {  // the same buffer row again
        std::memcpy(dst, dst - frame_width, size_t(frame_width) * sizeof(float));
        continue;
      }
      if (scale == 2) {
        for (int x = 0; x + 1 < frame_width; x += 2) {
          const float v = row[std::min(x / 2, width - 1)];
          dst[x] = v;
          dst[x + 1] = v;
        }
        if (frame_width & 1) dst[frame_width - 1] = row[column[size_t(frame_width - 1)]];
      } else {
        for (int x = 0; x < frame_width; ++x) dst[x] = row[column[size_t(x)]];
      }
    }
  });
  return out;
}

namespace {

// A line projected into the buffer, with its falloff peak values at both ends.
struct Splat {
  glm::vec2 a, b;
  float pa, pb;
  bool primary;
  int x0, x1, y0, y1;  // the bounding box of the falloff, clamped to the buffer
};

// Max-blends p * strength * (1 - d / radius) into every pixel within `radius` of segment ab
// (buffer pixel units) in rows [ylo, yhi]; marks pixels within 0.75 pixel of a primary line.
// Per pixel the arithmetic of a plain loop over the bounding box; each row visits only the
// x range that can lie within the radius (widened by a pixel, so rounding never drops one).
void splat_rows(FeatureBuffer& fb, const Splat& s, float radius, int ylo, int yhi) {
  const glm::vec2 a = s.a, b = s.b;
  const float pa = s.pa, pb = s.pb;
  const glm::vec2 ab = b - a;
  const float len2 = glm::dot(ab, ab);
  // A pixel centre within `radius` of the segment lies within `radius` of it along x and
  // along y; `reach` adds a margin far above the rounding of the distance computation.
  const float reach = radius + 0.05f;
  const int ylo2 = std::max({ylo, s.y0, int(std::floor(std::min(a.y, b.y) - reach - 0.5f))});
  const int yhi2 = std::min({yhi, s.y1, int(std::ceil(std::max(a.y, b.y) + reach - 0.5f))});
  const double r2 = double(radius) * double(radius);  // exact
  for (int y = ylo2; y <= yhi2; ++y) {
    int x0 = s.x0, x1 = s.x1;
    const float py = float(y) + 0.5f;
    if (ab.y != 0.0f) {  // the part of the segment within `reach` of this row's centre line
      float t0 = (py - reach - a.y) / ab.y, t1 = (py + reach - a.y) / ab.y;
      if (t0 > t1) std::swap(t0, t1);
      t0 = std::max(t0, 0.0f);
      t1 = std::min(t1, 1.0f);
      if (!(t0 <= t1)) continue;
      const float xa = a.x + t0 * ab.x, xb = a.x + t1 * ab.x;
      x0 = std::max(x0, int(std::floor(std::min(xa, xb) - reach - 0.5f)));
      x1 = std::min(x1, int(std::ceil(std::max(xa, xb) + reach - 0.5f)));
    } else {
      x0 = std::max(x0, int(std::floor(std::min(a.x, b.x) - reach - 0.5f)));
      x1 = std::min(x1, int(std::ceil(std::max(a.x, b.x) + reach - 0.5f)));
    }
    float* pf = &fb.p_feat[size_t(y) * size_t(fb.width)];
    uint8_t* prim = &fb.primary[size_t(y) * size_t(fb.width)];
    for (int x = x0; x <= x1; ++x) {
      if (pf[x] < 0.0f) continue;  // background stays background
      const glm::vec2 p{float(x) + 0.5f, py};
      const float t = len2 > 0.0f ? std::clamp(glm::dot(p - a, ab) / len2, 0.0f, 1.0f) : 0.0f;
      const glm::vec2 q = p - (a + t * ab);
      const float d2 = glm::dot(q, q);
      if (double(d2) > r2) continue;  // then sqrt(d2) >= radius too: skip the square root
      const float d = std::sqrt(d2);  // glm::length
      if (d >= radius) continue;
      const float v = (pa + (pb - pa) * t) * (1.0f - d / radius);
      pf[x] = std::max(pf[x], v);
      if (s.primary && d <= 0.75f) prim[x] = 1;
    }
  }
}

constexpr int kBandRows = 16;  // rows per parallel band of the splatting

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
  const int W = fb.width, H = fb.height;
  const size_t n = size_t(W) * size_t(H);
  fb.p_feat.resize(n);
  fb.primary.assign(n, 0);
  if (n == 0) return fb;
  // Object coverage, grown by a few pixels so a low-resolution buffer never drops an edge:
  // a (2r+1)^2 box dilation, done as a horizontal then a vertical running count.
  const int r = options.coverage_dilation;
  if (r < 0) {
    std::fill(fb.p_feat.begin(), fb.p_feat.end(), -1.0f);
  } else if (r <= 1) {  // the default: ORs of neighbours, branch-free
    constexpr float kInf = std::numeric_limits<float>::infinity();
    std::vector<uint8_t> obj(n), across(n);
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 16), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y < rows.end(); ++y) {
        const float* d = &coverage.depth[size_t(y) * size_t(W)];
        uint8_t* o = &obj[size_t(y) * size_t(W)];
        uint8_t* a = &across[size_t(y) * size_t(W)];
        for (int x = 0; x < W; ++x) o[x] = d[x] != kInf;
        if (r == 0) {
          std::memcpy(a, o, size_t(W));
        } else {
          a[0] = uint8_t(o[0] | (W > 1 ? o[1] : 0));
          for (int x = 1; x + 1 < W; ++x) a[x] = uint8_t(o[x - 1] | o[x] | o[x + 1]);
          if (W > 1) a[W - 1] = uint8_t(o[W - 2] | o[W - 1]);
        }
      }
    });
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 16), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y < rows.end(); ++y) {
        const uint8_t* c = &across[size_t(y) * size_t(W)];
        const uint8_t* u = r == 1 && y > 0 ? c - W : c;
        const uint8_t* v = r == 1 && y + 1 < H ? c + W : c;
        float* dst = &fb.p_feat[size_t(y) * size_t(W)];
        for (int x = 0; x < W; ++x) dst[x] = (u[x] | c[x] | v[x]) ? 0.0f : -1.0f;
      }
    });
  } else {
    constexpr float kInf = std::numeric_limits<float>::infinity();
    std::vector<uint8_t> across(n);  // object within r pixels along the row
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 16), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y < rows.end(); ++y) {
        const float* d = &coverage.depth[size_t(y) * size_t(W)];
        uint8_t* dst = &across[size_t(y) * size_t(W)];
        int count = 0;  // object pixels in [x - r, x + r]
        for (int x = 0; x < std::min(r, W); ++x) count += d[x] != kInf;
        for (int x = 0; x < W; ++x) {
          if (x + r < W) count += d[x + r] != kInf;
          if (x - r - 1 >= 0) count -= d[x - r - 1] != kInf;
          dst[x] = count > 0;
        }
      }
    });
    tbb::parallel_for(tbb::blocked_range<int>(0, W, 64), [&](const tbb::blocked_range<int>& cols) {
      const int c0 = cols.begin(), c1 = cols.end();
      std::vector<int> count(size_t(c1 - c0), 0);
      for (int y = 0; y < std::min(r, H); ++y)
        for (int x = c0; x < c1; ++x) count[size_t(x - c0)] += across[size_t(y) * size_t(W) + size_t(x)];
      for (int y = 0; y < H; ++y) {
        const uint8_t* add = y + r < H ? &across[size_t(y + r) * size_t(W)] : nullptr;
        const uint8_t* sub = y - r - 1 >= 0 ? &across[size_t(y - r - 1) * size_t(W)] : nullptr;
        float* dst = &fb.p_feat[size_t(y) * size_t(W)];
        for (int x = c0; x < c1; ++x) {
          int& c = count[size_t(x - c0)];
          if (add) c += add[x];
          if (sub) c -= sub[x];
          dst[x] = c > 0 ? 0.0f : -1.0f;
        }
      }
    });
  }
  // Lines, projected at the buffer's resolution, then splatted band by band in parallel
  // (a pixel's value is a max over the lines, so the order does not matter).
  const ScreenProjection proj(camera, W, H);
  const float radius = std::max(1.0f, options.falloff_px / float(options.scale));
  std::vector<Splat> splats;
  splats.reserve(visible.segments.size());
  for (const LineSegment& s : visible.segments) {
    const float p = priorities.of(s.type);
    if (p <= 0.0f) continue;
    Splat sp;
    float da, db;
    if (!proj.project(s.a, sp.a, da) || !proj.project(s.b, sp.b, db)) continue;
    const bool primary = s.type == FeatureType::Contour || s.type == FeatureType::Silhouette;
    sp.pa = p * std::clamp(s.strength_a, 0.0f, 1.0f);
    sp.pb = p * std::clamp(s.strength_b, 0.0f, 1.0f);
    sp.primary = primary && p >= 1.0f;
    sp.x0 = std::max(0, int(std::floor(std::min(sp.a.x, sp.b.x) - radius)));
    sp.x1 = std::min(W - 1, int(std::ceil(std::max(sp.a.x, sp.b.x) + radius)));
    sp.y0 = std::max(0, int(std::floor(std::min(sp.a.y, sp.b.y) - radius)));
    sp.y1 = std::min(H - 1, int(std::ceil(std::max(sp.a.y, sp.b.y) + radius)));
    if (sp.x0 > sp.x1 || sp.y0 > sp.y1) continue;
    splats.push_back(sp);
  }
  const int bands = (H + kBandRows - 1) / kBandRows;
  std::vector<uint32_t> start(size_t(bands) + 1, 0);
  for (const Splat& sp : splats)
    for (int b = sp.y0 / kBandRows; b <= sp.y1 / kBandRows; ++b) ++start[size_t(b) + 1];
  for (int b = 0; b < bands; ++b) start[size_t(b) + 1] += start[size_t(b)];
  std::vector<uint32_t> in_band(start.back());
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (uint32_t i = 0; i < splats.size(); ++i)
      for (int b = splats[i].y0 / kBandRows; b <= splats[i].y1 / kBandRows; ++b) in_band[fill[size_t(b)]++] = i;
  }
  tbb::parallel_for(0, bands, [&](int b) {
    const int ylo = b * kBandRows, yhi = std::min(H, ylo + kBandRows) - 1;
    for (uint32_t k = start[size_t(b)]; k < start[size_t(b) + 1]; ++k) splat_rows(fb, splats[in_band[k]], radius, ylo, yhi);
  });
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
