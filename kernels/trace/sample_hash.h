#pragma once
// Deterministic per-pixel random numbers: a frame is reproducible whatever the thread
// schedule, because every sample is a pure function of (pixel, sample index, purpose).
#include <algorithm>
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

// Point i of the (0,2)-sequence (van der Corput, Sobol's second dimension) under a random
// digital shift: the first 2^m points of a pixel stratify the unit square in every
// elementary interval, so n AO rays see the hemisphere evenly instead of in clumps.
inline uint32_t reverse_bits(uint32_t v) {
  v = ((v >> 1) & 0x55555555u) | ((v & 0x55555555u) << 1);
  v = ((v >> 2) & 0x33333333u) | ((v & 0x33333333u) << 2);
  v = ((v >> 4) & 0x0f0f0f0fu) | ((v & 0x0f0f0f0fu) << 4);
  v = ((v >> 8) & 0x00ff00ffu) | ((v & 0x00ff00ffu) << 8);
  return (v >> 16) | (v << 16);
}

inline uint32_t sobol_second_dimension(uint32_t i) {
  uint32_t x = 0;
  for (uint32_t v = 1u << 31; i; i >>= 1, v ^= v >> 1)
    if (i & 1u) x ^= v;
  return x;
}

struct UnitSquarePoint {
  float u1, u2;
};

// pixel_seed picks the shift: one per pixel and purpose, so neighbours do not share a pattern.
inline UnitSquarePoint stratified_point(uint32_t i, uint32_t pixel_seed) {
  const uint32_t shift1 = pcg_hash(pixel_seed), shift2 = pcg_hash(pixel_seed ^ 0x9e3779b9u);
  return {to_unit_float(reverse_bits(i) ^ shift1), to_unit_float(sobol_second_dimension(i) ^ shift2)};
}

// Cosine-weighted direction in the hemisphere around unit n for a point of the unit square;
// the map keeps the square's stratification (equal areas go to equal solid-angle weights).
inline glm::vec3 cosine_hemisphere(const glm::vec3& n, UnitSquarePoint p) {
  const float r = std::sqrt(p.u1);
  const float phi = 6.2831853f * p.u2;
  // Orthonormal basis (Duff et al. 2017), branch-free and robust at the poles.
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float b = n.x * n.y * a;
  const glm::vec3 t{1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x};
  const glm::vec3 bt{b, sign + n.y * n.y * a, -n.y};
  return glm::normalize(t * (r * std::cos(phi)) + bt * (r * std::sin(phi)) + n * std::sqrt(std::max(0.0f, 1.0f - p.u1)));
}

}  // namespace hardline
