#pragma once
// Deterministic per-pixel random numbers: a frame is reproducible whatever the thread
// schedule, because every sample is a pure function of (pixel, sample index, purpose).
#include <cmath>
#include <cstdint>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

namespace hardline {

inline uint32_t pcg_hash(uint32_t v) {
  const uint32_t state = v * 747796405u + 2891336453u;
  const uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  return (word >> 22u) ^ word;
}

inline uint32_t sample_seed(uint32_t x, uint32_t y, uint32_t sample, uint32_t purpose) {
  return pcg_hash(x ^ pcg_hash(y ^ pcg_hash(sample ^ pcg_hash(purpose))));
}

inline float to_unit_float(uint32_t bits) { return float(bits >> 8) * (1.0f / 16777216.0f); }

// Cosine-weighted direction in the hemisphere around unit n.
inline glm::vec3 cosine_hemisphere(const glm::vec3& n, uint32_t seed) {
  const float u1 = to_unit_float(pcg_hash(seed));
  const float u2 = to_unit_float(pcg_hash(seed ^ 0x9e3779b9u));
  const float r = std::sqrt(u1);
  const float phi = 6.2831853f * u2;
  // Orthonormal basis (Duff et al. 2017), branch-free and robust at the poles.
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float b = n.x * n.y * a;
  const glm::vec3 t{1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x};
  const glm::vec3 bt{b, sign + n.y * n.y * a, -n.y};
  return glm::normalize(t * (r * std::cos(phi)) + bt * (r * std::sin(phi)) + n * std::sqrt(std::max(0.0f, 1.0f - u1)));
}

}  // namespace hardline
