#pragma once
// A 1D transfer function for direct volume rendering: piecewise-linear RGB and opacity over
// the volume's normalised value range [0, 1] (VolumeData::normalized), from JSON or a CT
// preset. Opacity is per reference length (the volume's smallest voxel spacing): a slab one
// voxel thick of constant value u lets 1 - opacity(u) of the light through (Beer-Lambert:
// extinction = -ln(1 - opacity) per voxel). Immutable once made; changing it swaps the whole
// object and never touches the volume.
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

namespace hardline {

class TransferFunctionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct TfPoint {
  float value = 0.0f;          // in [0, 1], strictly increasing along the list
  glm::vec3 color{1.0f};       // linear RGB in [0, 1]
  float opacity = 0.0f;        // in [0, 1]
};

class TransferFunction {
 public:
  static constexpr int kLutSize = 1024;

  TransferFunction() = default;
  // Validates (at least one point, values in [0, 1] strictly increasing, colours and
  // opacities finite in [0, 1]) and bakes the lookup table. Throws TransferFunctionError.
  TransferFunction(std::vector<TfPoint> points, std::string name = "custom");

  const std::string& name() const { return name_; }
  const std::vector<TfPoint>& points() const { return points_; }
  bool empty() const { return points_.empty(); }

  // The exact piecewise-linear value (rgb, opacity); constant beyond the end points.
  glm::vec4 eval(float u) const;
  // The baked table, linearly interpolated: what the renderer uses.
  glm::vec4 lookup(float u) const {
    float x = u * float(kLutSize - 1);
    x = x < 0.0f ? 0.0f : (x > float(kLutSize - 1) ? float(kLutSize - 1) : x);
    const int i = int(x);
    const int j = i + 1 < kLutSize ? i + 1 : i;
    const float f = x - float(i);
    return lut_[size_t(i)] * (1.0f - f) + lut_[size_t(j)] * f;
  }
  // The largest opacity lookup() can return for u in [u0, u1] (conservative: empty-space
  // skipping relies on it being 0 only where every lookup is 0).
  float max_opacity(float u0, float u1) const;
  // Highest-opacity-first summary for the feature code: the opacity at u (exact).
  float opacity(float u) const { return eval(u).a; }

  std::string to_json() const;

 private:
  std::string name_;
  std::vector<TfPoint> points_;
  std::vector<glm::vec4> lut_;
};

// {"name": "...", "points": [{"value": v, "color": [r, g, b], "opacity": a}, ...]}; each
// point may also be the array [v, r, g, b, a]. {"preset": "ct-bone"} names a preset.
TransferFunction parse_transfer_function(const std::string& json_text);
// What a volume gets when nothing names a transfer function.
inline constexpr const char* kDefaultTransferFunction = "ct-bone";
// "ct-bone", "ct-skin", "ct-soft-tissue".
TransferFunction transfer_function_preset(const std::string& name);
std::vector<std::string> transfer_function_preset_names();
// A preset name, or a path to a JSON file. Throws TransferFunctionError.
TransferFunction load_transfer_function(const std::string& preset_or_path);

}  // namespace hardline
