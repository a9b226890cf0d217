#include "trace/shading.h"

namespace hardline {

ShadingSettings shading_preset(ShadingPreset preset) {
  ShadingSettings s;
  s.preset = preset;
  switch (preset) {
    case ShadingPreset::SciVis:
      break;
    case ShadingPreset::Fast:
      s.ao_samples = 0;
      s.specular = false;
      s.bounces = 0;
      break;
    case ShadingPreset::Primary:
      s.shadows = false;
      s.ao_samples = 0;
      s.specular = false;
      s.bounces = 0;
      break;
  }
  return s;
}

ShadingPreset parse_shading_preset(const std::string& name) {
  if (name == "scivis") return ShadingPreset::SciVis;
  if (name == "fast") return ShadingPreset::Fast;
  if (name == "primary") return ShadingPreset::Primary;
  throw std::invalid_argument("unknown shading '" + name + "' (choose scivis, fast or primary)");
}

std::string to_string(ShadingPreset preset) {
  switch (preset) {
    case ShadingPreset::SciVis: return "scivis";
    case ShadingPreset::Fast: return "fast";
    case ShadingPreset::Primary: return "primary";
  }
  return "scivis";
}

}  // namespace hardline
