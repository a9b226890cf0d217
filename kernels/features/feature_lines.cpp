#include "features/feature_lines.h"

#include <cctype>
#include <sstream>

namespace hardline {

namespace {
constexpr const char* kNames[kFeatureTypeCount] = {"contours", "silhouettes", "suggestive",
                                                   "highlights", "ridges", "valleys"};
constexpr const char* kSingular[kFeatureTypeCount] = {"contour", "silhouette", "suggestive-contours",
                                                      "highlight", "ridge", "valley"};

std::string trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}
}  // namespace

std::string to_string(FeatureType type) { return kNames[size_t(type)]; }

FeatureTypeMask parse_feature_types(const std::string& text) {
  FeatureTypeMask mask = 0;
  std::stringstream ss(text);
  std::string word;
  while (std::getline(ss, word, ',')) {
    word = trim(word);
    if (word.empty()) continue;
    if (word == "all") {
      mask |= kAllFeatureTypes;
      continue;
    }
    bool found = false;
    for (int i = 0; i < kFeatureTypeCount; ++i)
      if (word == kNames[i] || word == kSingular[i]) {
        mask |= 1u << unsigned(i);
        found = true;
      }
    if (!found)
      throw FeatureError("unknown line type '" + word +
                         "': choose from contours, silhouettes, suggestive, highlights, ridges, valleys (or all)");
  }
  if (mask == 0)
    throw FeatureError("no line types given: name at least one of contours, silhouettes, suggestive, highlights, "
                       "ridges, valleys");
  return mask;
}

void FeatureLines::append(const std::vector<LineSegment>& more) {
  segments.insert(segments.end(), more.begin(), more.end());
  for (const LineSegment& s : more) ++count[size_t(s.type)];
}

}  // namespace hardline
