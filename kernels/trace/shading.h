#pragma once
// What a full-quality frame looks like: the OSPRay SciVis look (Lambert/Phong, one
// directional light plus ambient, hard shadows, ambient occlusion, glass).
#include <memory>
#include <stdexcept>
#include <string>

#include <glm/vec3.hpp>

namespace hardline {

class VolumeStyle;  // trace/volume_render.h

enum class ShadingPreset {
  SciVis,   // the full-quality look: shadows, AO, specular, glass
  Fast,     // primary + Lambert + shadow, for comparisons
  Primary,  // primary rays + Lambert only: what the tracing benchmark compares to bare Embree
};

struct ShadingSettings {
  ShadingPreset preset = ShadingPreset::SciVis;
  bool shadows = true;
  bool specular = true;
  int ao_samples = 16;        // per covered pixel; 0 switches AO off
  float ao_distance = 0.25f;  // AO ray length as a fraction of the scene's bounding radius
  int bounces = 8;            // glass reflection/refraction depth limit
  glm::vec3 background{0.16f, 0.17f, 0.20f};  // linear
  glm::vec3 light_direction{-0.45f, 0.8f, 0.4f};  // towards the light; normalised at use
  float light_intensity = 0.9f;
  float ambient_intensity = 0.35f;
  // Volume scenes: transfer function and marching parameters (null: default_volume_style()).
  std::shared_ptr<const VolumeStyle> volume;
};

ShadingSettings shading_preset(ShadingPreset preset);

// The rays a covered mesh pixel casts in `shading`: its primary ray, the shadow ray, the AO
// rays (what a pixel costs, against another look, in FrameSession's and admission's reckoning).
inline double covered_pixel_rays(bool shadows, int ao_samples) {
  return 1.0 + (shadows ? 1.0 : 0.0) + double(ao_samples);
}
inline double covered_pixel_rays(const ShadingSettings& s) { return covered_pixel_rays(s.shadows, s.ao_samples); }
// "scivis", "fast", "primary"; throws std::invalid_argument naming the choices.
ShadingPreset parse_shading_preset(const std::string& name);
std::string to_string(ShadingPreset preset);

}  // namespace hardline
