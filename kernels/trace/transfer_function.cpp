#include "trace/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

namespace hardline {

namespace {

bool in_unit(float x) { return std::isfinite(x) && x >= 0.0f && x <= 1.0f; }

std::string point_label(size_t i) { return "transfer function point " + std::to_string(i); }

float number(const nlohmann::json& j, const std::string& what) {
  if (!j.is_number()) throw TransferFunctionError(what + " must be a number, got " + j.dump());
  return j.get<float>();
}

TfPoint parse_point(const nlohmann::json& j, size_t i) {
  TfPoint p;
  if (j.is_array()) {
    if (j.size() != 5) throw TransferFunctionError(point_label(i) + ": an array point is [value, r, g, b, opacity]");
    p.value = number(j[0], point_label(i) + " value");
    p.color = {number(j[1], point_label(i) + " red"), number(j[2], point_label(i) + " green"),
               number(j[3], point_label(i) + " blue")};
    p.opacity = number(j[4], point_label(i) + " opacity");
    return p;
  }
  if (!j.is_object()) throw TransferFunctionError(point_label(i) + " must be an object or [value, r, g, b, opacity]");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "value" && it.key() != "color" && it.key() != "opacity")
      throw TransferFunctionError(point_label(i) + ": unknown key '" + it.key() + "' (value, color, opacity)");
  if (!j.contains("value")) throw TransferFunctionError(point_label(i) + ": 'value' is missing");
  p.value = number(j["value"], point_label(i) + " value");
  if (j.contains("color")) {
    const auto& c = j["color"];
    if (!c.is_array() || c.size() != 3) throw TransferFunctionError(point_label(i) + ": 'color' must be [r, g, b]");
    p.color = {number(c[0], point_label(i) + " red"), number(c[1], point_label(i) + " green"),
               number(c[2], point_label(i) + " blue")};
  }
  if (!j.contains("opacity")) throw TransferFunctionError(point_label(i) + ": 'opacity' is missing");
  p.opacity = number(j["opacity"], point_label(i) + " opacity");
  return p;
}

}  // namespace

TransferFunction::TransferFunction(std::vector<TfPoint> points, std::string name)
    : name_(std::move(name)), points_(std::move(points)) {
  if (points_.empty()) throw TransferFunctionError("a transfer function needs at least one point");
  for (size_t i = 0; i < points_.size(); ++i) {
    const TfPoint& p = points_[i];
    if (!in_unit(p.value))
      throw TransferFunctionError(point_label(i) + ": value " + std::to_string(p.value) + " is outside [0, 1]");
    if (i > 0 && !(p.value > points_[i - 1].value))
      throw TransferFunctionError(point_label(i) + ": values must increase strictly (" +
                                  std::to_string(points_[i - 1].value) + " then " + std::to_string(p.value) + ")");
    if (!in_unit(p.color.r) || !in_unit(p.color.g) || !in_unit(p.color.b))
      throw TransferFunctionError(point_label(i) + ": colour components must be in [0, 1]");
    if (!in_unit(p.opacity))
      throw TransferFunctionError(point_label(i) + ": opacity " + std::to_string(p.opacity) + " is outside [0, 1]");
  }
  lut_.resize(kLutSize);
  for (int i = 0; i < kLutSize; ++i) lut_[size_t(i)] = eval(float(i) / float(kLutSize - 1));
}

glm::vec4 TransferFunction::eval(float u) const {
  if (points_.empty()) return glm::vec4(0.0f);
  const auto rgba = [](const TfPoint& p) { return glm::vec4(p.color, p.opacity); };
  if (!(u > points_.front().value)) return rgba(points_.front());
  if (u >= points_.back().value) return rgba(points_.back());
  const auto it = std::upper_bound(points_.begin(), points_.end(), u,
                                   [](float x, const TfPoint& p) { return x < p.value; });
  const TfPoint& b = *it;
  const TfPoint& a = *(it - 1);
  const float f = (u - a.value) / (b.value - a.value);
  return rgba(a) * (1.0f - f) + rgba(b) * f;
}

float TransferFunction::max_opacity(float u0, float u1) const {
  if (lut_.empty()) return 0.0f;
  // NaN goes to 0 (std::clamp would pass it on, and int(NaN) is undefined).
  const auto index = [](float u) {
    const float i = u * float(kLutSize - 1);
    return i >= 0.0f ? std::min(i, float(kLutSize - 1)) : 0.0f;
  };
  const int i0 = int(std::floor(index(std::min(u0, u1))));
  const int i1 = int(std::ceil(index(std::max(u0, u1))));
  float m = 0.0f;
  for (int i = i0; i <= i1; ++i) m = std::max(m, lut_[size_t(i)].a);
  return m;
}

std::string TransferFunction::to_json() const {
  nlohmann::json j;
  j["name"] = name_;
  j["points"] = nlohmann::json::array();
  for (const TfPoint& p : points_)
    j["points"].push_back({{"value", p.value}, {"color", {p.color.r, p.color.g, p.color.b}}, {"opacity", p.opacity}});
  return j.dump();
}

TransferFunction parse_transfer_function(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw TransferFunctionError(std::string("transfer function: not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw TransferFunctionError("transfer function: expected a JSON object with 'points'");
  if (j.contains("preset")) {
    if (!j["preset"].is_string()) throw TransferFunctionError("transfer function: 'preset' must be a string");
    return transfer_function_preset(j["preset"].get<std::string>());
  }
  if (!j.contains("points") || !j["points"].is_array())
    throw TransferFunctionError("transfer function: 'points' must be an array of points");
  std::vector<TfPoint> points;
  for (size_t i = 0; i < j["points"].size(); ++i) points.push_back(parse_point(j["points"][i], i));
  std::string name = "custom";
  if (j.contains("name")) {
    if (!j["name"].is_string()) throw TransferFunctionError("transfer function: 'name' must be a string");
    name = j["name"].get<std::string>();
  }
  return TransferFunction(std::move(points), name);
}

// The shared CT volumes are normalised to [0, 1] over their own range (data/README.md); the
// presets are tuned on their histograms: air and haze low, soft material in the middle,
// dense material (bone, metal) high.
TransferFunction transfer_function_preset(const std::string& name) {
  // Bone (and metal in the engine): only the densest material, opaque.
  if (name == "ct-bone")
    return TransferFunction({{0.00f, {0.0f, 0.0f, 0.0f}, 0.0f},
                             {0.68f, {0.85f, 0.78f, 0.65f}, 0.0f},
                             {0.82f, {0.93f, 0.88f, 0.78f}, 0.7f},
                             {1.00f, {1.00f, 1.00f, 0.96f}, 1.0f}},
                            name);
  // Skin: the first surface out of the air, opaque.
  if (name == "ct-skin")
    return TransferFunction({{0.00f, {0.0f, 0.0f, 0.0f}, 0.0f},
                             {0.10f, {0.80f, 0.55f, 0.45f}, 0.0f},
                             {0.20f, {0.90f, 0.66f, 0.55f}, 0.6f},
                             {1.00f, {1.00f, 0.95f, 0.90f}, 0.9f}},
                            name);
  // Soft tissue: the middle of the range faint and reddish, bone opaque behind it.
  if (name == "ct-soft-tissue")
    return TransferFunction({{0.00f, {0.0f, 0.0f, 0.0f}, 0.0f},
                             {0.30f, {0.60f, 0.22f, 0.15f}, 0.0f},
                             {0.55f, {0.80f, 0.35f, 0.25f}, 0.02f},
                             {0.66f, {0.90f, 0.55f, 0.40f}, 0.05f},
                             {0.74f, {0.95f, 0.85f, 0.75f}, 0.02f},
                             {0.86f, {1.00f, 0.97f, 0.92f}, 0.6f},
                             {1.00f, {1.00f, 1.00f, 1.00f}, 0.9f}},
                            name);
  std::string names;
  for (const std::string& n : transfer_function_preset_names()) names += (names.empty() ? "" : ", ") + n;
  throw TransferFunctionError("unknown transfer function preset '" + name + "' (presets: " + names +
                              "; or a path to a .json file)");
}

std::vector<std::string> transfer_function_preset_names() { return {"ct-bone", "ct-skin", "ct-soft-tissue"}; }

TransferFunction load_transfer_function(const std::string& preset_or_path) {
  const auto names = transfer_function_preset_names();
  if (std::find(names.begin(), names.end(), preset_or_path) != names.end())
    return transfer_function_preset(preset_or_path);
  std::ifstream f(preset_or_path);
  if (!f) {
    std::string list;
    for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
    throw TransferFunctionError("transfer function '" + preset_or_path + "': no such file or preset (presets: " +
                                list + ")");
  }
  std::stringstream ss;
  ss << f.rdbuf();
  try {
    return parse_transfer_function(ss.str());
  } catch (const TransferFunctionError& e) {
    throw TransferFunctionError(preset_or_path + ": " + e.what());
  }
}

}  // namespace hardline
