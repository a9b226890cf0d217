#pragma once
// Drawing visible lines for people: anti-aliased strokes over an 8-bit image (PNG) or an
// SVG document, one colour per type (docs/design.md "Feature lines"; paper Fig. 2).
#include <string>

#include <glm/vec3.hpp>

#include "common/image.h"
#include "features/feature_lines.h"
#include "features/visibility.h"

namespace hardline {

struct LineStyle {
  glm::vec3 color;  // display-referred sRGB, 0..1
  float width_px;
};

// rtsc's "Draw Colors" palette where it has one, darker where it would vanish on white.
LineStyle line_style(FeatureType type);

// Strokes every segment whose type is in `types` (drawn in a fixed order, silhouettes last),
// alpha = coverage x the segment's strength.
void draw_lines(ImageRGB8& image, const ScreenProjection& projection, const FeatureLines& lines,
                FeatureTypeMask types, float width_scale = 1.0f);

// An SVG document of the lines on white, one group per type.
std::string lines_svg(const ScreenProjection& projection, const FeatureLines& lines, FeatureTypeMask types,
                      float width_scale = 1.0f);

}  // namespace hardline
