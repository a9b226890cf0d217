#pragma once
// Object-space NPR lines (docs/design.md "Feature lines"): the types, the segment lists they
// come out as, and the thresholds, with the defaults of rtsc (DeCarlo & Rusinkiewicz,
// rtsc.cc: sug_thresh, sh_thresh, rv_thresh and the 0.03 fade).
#include <array>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

namespace hardline {

class FeatureError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

enum class FeatureType : uint8_t { Contour, Silhouette, Suggestive, Highlight, Ridge, Valley };
constexpr int kFeatureTypeCount = 6;

// A set of types as bits (1 << int(type)).
using FeatureTypeMask = uint32_t;
constexpr FeatureTypeMask bit(FeatureType t) { return 1u << unsigned(t); }
constexpr FeatureTypeMask kAllFeatureTypes = (1u << kFeatureTypeCount) - 1;
constexpr FeatureTypeMask kViewDependentTypes =
    bit(FeatureType::Contour) | bit(FeatureType::Silhouette) | bit(FeatureType::Suggestive) | bit(FeatureType::Highlight);

// "contours", "silhouettes", "suggestive", "highlights", "ridges", "valleys".
std::string to_string(FeatureType type);
// Comma-separated names as above (singular forms accepted too); throws FeatureError naming
// the bad word and the choices. An empty list is an error.
FeatureTypeMask parse_feature_types(const std::string& text);

// A straight piece of a line on the mesh, with the line's strength (0..1, rtsc's faded
// alpha) at both ends.
struct LineSegment {
  glm::vec3 a, b;
  float strength_a = 1.0f, strength_b = 1.0f;
  FeatureType type = FeatureType::Contour;
};

struct FeatureLines {
  std::vector<LineSegment> segments;
  std::array<size_t, kFeatureTypeCount> count{};  // segments per type

  void add(const LineSegment& s) {
    segments.push_back(s);
    ++count[size_t(s.type)];
  }
  void append(const std::vector<LineSegment>& more);
  void clear() {
    segments.clear();
    count.fill(0);
  }
  size_t count_of(FeatureType t) const { return count[size_t(t)]; }
};

// Dimensionless thresholds; each is divided by the mesh's feature size (or its square) as
// rtsc does, so one default serves meshes of any scale.
struct LineThresholds {
  float suggestive = 0.01f;  // rtsc sug_thresh: D_w kr / |w| test, / feature_size^2
  float highlight = 0.02f;   // rtsc sh_thresh, / feature_size^2
  float ridge_valley = 0.1f; // rtsc rv_thresh: |k1| threshold, / feature_size
  float fade = 0.03f;        // rtsc's faded alpha for suggestive lines, / feature_size^2
  bool faded = true;         // strength fades to 0 at the thresholds (rtsc draw_faded)
};

}  // namespace hardline
