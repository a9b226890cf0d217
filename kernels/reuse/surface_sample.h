#pragma once
// What a traced pixel keeps so that a later frame can show it again from another camera
// (reverse reprojection caching, Nehab et al. 2007; the render cache, Walter et al. 1999):
// where the ray hit, which way the surface faces, and the part of its radiance that does not
// depend on the viewer. The Phong highlight, the only view-dependent term of an opaque
// SciVis surface, is evaluated again for the new view from the kept normal and material.
#include <cmath>
#include <cstdint>
#include <cstring>

#include <glm/geometric.hpp>
#include <glm/gtc/packing.hpp>
#include <glm/packing.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace hardline {

struct SurfaceSample {
  glm::vec3 position{0.0f};  // world space
  uint32_t normal = 0;       // shading normal, octahedral, 2 x 16 bits
  uint32_t geometric = 0;    // geometric normal facing the eye it was traced from, likewise
  uint16_t diffuse[3] = {0, 0, 0};  // half floats: ambient x AO + Lambert x shadow, linear
  uint16_t material = 0;     // SceneData::materials index, for the highlight
  uint8_t ao_samples = 0;    // AO rays the value averages (0: a look without AO)
  uint8_t flags = 0;         // kReusable, kLit
  uint16_t age = 0;          // frames since it was traced, saturating

  static constexpr uint8_t kReusable = 1;  // an opaque hit in the session's own look
  static constexpr uint8_t kLit = 2;       // the light reaches it (facing, not in shadow): a highlight may show
  bool reusable() const { return flags & kReusable; }
};
static_assert(sizeof(SurfaceSample) == 32, "a surface sample is 32 bytes");

// Octahedral encoding of a unit vector (Cigolle et al. 2014), 16 bits a coordinate.
inline uint32_t pack_unit_vector(const glm::vec3& n) {
  const float l1 = std::abs(n.x) + std::abs(n.y) + std::abs(n.z);
  glm::vec2 p = l1 > 0.0f ? glm::vec2(n.x, n.y) / l1 : glm::vec2(0.0f);
  if (n.z < 0.0f) {
    const glm::vec2 q = p;
    p.x = (1.0f - std::abs(q.y)) * (q.x >= 0.0f ? 1.0f : -1.0f);
    p.y = (1.0f - std::abs(q.x)) * (q.y >= 0.0f ? 1.0f : -1.0f);
  }
  return glm::packSnorm2x16(p);
}

// The direction pack_unit_vector packed, not yet of unit length.
inline glm::vec3 unpack_direction(uint32_t bits) {
  const glm::vec2 p = glm::unpackSnorm2x16(bits);
  glm::vec3 n(p.x, p.y, 1.0f - std::abs(p.x) - std::abs(p.y));
  if (n.z < 0.0f) {
    const float x = n.x;
    n.x = (1.0f - std::abs(n.y)) * (x >= 0.0f ? 1.0f : -1.0f);
    n.y = (1.0f - std::abs(x)) * (n.y >= 0.0f ? 1.0f : -1.0f);
  }
  return n;
}

inline glm::vec3 unpack_unit_vector(uint32_t bits) { return glm::normalize(unpack_direction(bits)); }

// Whether the unit vector packed in `bits` points into the half-space of `v` (no normalising).
inline bool faces(uint32_t bits, const glm::vec3& v) { return glm::dot(unpack_direction(bits), v) > 0.0f; }

inline void pack_diffuse(const glm::vec3& c, uint16_t out[3]) {
  out[0] = glm::packHalf1x16(c.x);
  out[1] = glm::packHalf1x16(c.y);
  out[2] = glm::packHalf1x16(c.z);
}

// Half to float for what pack_diffuse writes (not negative, not infinite): a shift and an
// add, not glm's general conversion with its branches (a reused sample's largest cost).
// A subnormal half (below 6e-5, darker than the first display code) reads as 0.
inline float half_to_float(uint16_t h) {
  const uint32_t bits = h & 0x7C00u ? ((uint32_t(h) & 0x7FFFu) << 13) + 0x38000000u : 0u;
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

inline glm::vec3 unpack_diffuse(const uint16_t in[3]) {
  return {half_to_float(in[0]), half_to_float(in[1]), half_to_float(in[2])};
}

}  // namespace hardline
