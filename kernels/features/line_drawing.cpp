#include "features/line_drawing.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <glm/geometric.hpp>

namespace hardline {

namespace {

// Back to front: the strongest features (contours, then silhouettes) end on top.
constexpr FeatureType kDrawOrder[kFeatureTypeCount] = {FeatureType::Valley,     FeatureType::Ridge,
                                                       FeatureType::Highlight,  FeatureType::Suggestive,
                                                       FeatureType::Contour,    FeatureType::Silhouette};

void stroke(ImageRGB8& img, glm::vec2 a, glm::vec2 b, float sa, float sb, const LineStyle& st, float width) {
  const float half = 0.5f * width;
  const int x0 = std::max(0, int(std::floor(std::min(a.x, b.x) - half - 1.0f)));
  const int y0 = std::max(0, int(std::floor(std::min(a.y, b.y) - half - 1.0f)));
  const int x1 = std::min(img.width - 1, int(std::ceil(std::max(a.x, b.x) + half + 1.0f)));
  const int y1 = std::min(img.height - 1, int(std::ceil(std::max(a.y, b.y) + half + 1.0f)));
  const glm::vec2 d = b - a;
  const float l2 = glm::dot(d, d);
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const glm::vec2 p(float(x) + 0.5f, float(y) + 0.5f);
      const float t = l2 > 0.0f ? std::clamp(glm::dot(p - a, d) / l2, 0.0f, 1.0f) : 0.0f;
      const float dist = glm::length(p - (a + t * d));
      const float cover = std::clamp(half + 0.5f - dist, 0.0f, 1.0f);
      const float alpha = cover * std::clamp(sa + t * (sb - sa), 0.0f, 1.0f);
      if (alpha <= 0.0f) continue;
      uint8_t* px = img.pixel(x, y);
      for (int c = 0; c < 3; ++c)
        px[c] = uint8_t(std::lround(float(px[c]) * (1.0f - alpha) + 255.0f * st.color[c] * alpha));
    }
}

bool screen_segment(const ScreenProjection& proj, const LineSegment& s, glm::vec2& a, glm::vec2& b) {
  float da, db;
  return proj.project(s.a, a, da) && proj.project(s.b, b, db);
}

}  // namespace

LineStyle line_style(FeatureType type) {
  switch (type) {
    case FeatureType::Contour: return {{0.0f, 0.45f, 0.0f}, 2.0f};
    case FeatureType::Silhouette: return {{0.0f, 0.0f, 0.0f}, 3.0f};
    case FeatureType::Suggestive: return {{0.0f, 0.15f, 0.85f}, 2.0f};
    case FeatureType::Highlight: return {{0.85f, 0.1f, 0.1f}, 2.0f};
    case FeatureType::Ridge: return {{0.55f, 0.0f, 0.55f}, 1.5f};
    case FeatureType::Valley: return {{0.65f, 0.38f, 0.1f}, 1.5f};
  }
  return {{0, 0, 0}, 1.0f};
}

void draw_lines(ImageRGB8& image, const ScreenProjection& proj, const FeatureLines& lines, FeatureTypeMask types,
                float width_scale) {
  for (FeatureType type : kDrawOrder) {
    if (!(types & bit(type))) continue;
    const LineStyle st = line_style(type);
    for (const LineSegment& s : lines.segments) {
      if (s.type != type) continue;
      glm::vec2 a, b;
      if (screen_segment(proj, s, a, b)) stroke(image, a, b, s.strength_a, s.strength_b, st, st.width_px * width_scale);
    }
  }
}

std::string lines_svg(const ScreenProjection& proj, const FeatureLines& lines, FeatureTypeMask types,
                      float width_scale) {
  std::string svg;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" "
                "height=\"%d\" viewBox=\"0 0 %d %d\">\n<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/>\n",
                proj.width, proj.height, proj.width, proj.height);
  svg += buf;
  for (FeatureType type : kDrawOrder) {
    if (!(types & bit(type))) continue;
    const LineStyle st = line_style(type);
    std::snprintf(buf, sizeof buf,
                  "<g id=\"%s\" stroke=\"rgb(%d,%d,%d)\" stroke-width=\"%.2f\" stroke-linecap=\"round\" fill=\"none\">\n",
                  to_string(type).c_str(), int(st.color.r * 255.0f), int(st.color.g * 255.0f),
                  int(st.color.b * 255.0f), double(st.width_px * width_scale));
    svg += buf;
    for (const LineSegment& s : lines.segments) {
      if (s.type != type) continue;
      glm::vec2 a, b;
      if (!screen_segment(proj, s, a, b)) continue;
      const float alpha = std::clamp(0.5f * (s.strength_a + s.strength_b), 0.0f, 1.0f);
      if (alpha <= 0.0f) continue;
      if (alpha < 0.999f)
        std::snprintf(buf, sizeof buf, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" stroke-opacity=\"%.2f\"/>\n",
                      double(a.x), double(a.y), double(b.x), double(b.y), double(alpha));
      else
        std::snprintf(buf, sizeof buf, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\"/>\n", double(a.x),
                      double(a.y), double(b.x), double(b.y));
      svg += buf;
    }
    svg += "</g>\n";
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace hardline
