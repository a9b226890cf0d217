#pragma once
// Everything a worker needs to trace pixels of one frame: scene, ray generator, shading.
#include <cstdint>

#include <glm/vec3.hpp>

#include "common/image.h"
#include "reuse/surface_sample.h"
#include "scene/scene.h"
#include "trace/camera.h"
#include "trace/shading.h"

namespace hardline {

// Rays cast, by kind; summed over workers (integers, so the sum is order-independent).
struct RayCounters {
  uint64_t primary = 0;
  uint64_t shadow = 0;
  uint64_t ao = 0;
  uint64_t secondary = 0;  // glass reflection/refraction
  uint64_t total() const { return primary + shadow + ao + secondary; }
  RayCounters& operator+=(const RayCounters& o) {
    primary += o.primary; shadow += o.shadow; ao += o.ao; secondary += o.secondary;
    return *this;
  }
};

struct TraceContext {
  const Scene& scene;
  PinholeRays rays;
  ShadingSettings shading;
  int width;
  int height;
  float epsilon;      // ray offset, relative to the scene size
  float ao_distance;  // absolute
  glm::vec3 light;    // unit, towards the light
  // Whether what these rays see may be shown again in later frames (SurfaceSample): not for
  // a cheaper look than the session's own (the coarse base lattice).
  bool reusable_look = true;
  // Which of a pixel's samples these rays are (render_accumulated): 0 is the pixel's centre
  // with AO rays [0, n) of its stratified sequence, the 1-sample-per-pixel image; k > 0 a
  // stratified position in the pixel with AO rays [k n, (k + 1) n) of the same sequence.
  uint32_t sample_index = 0;

  TraceContext(const Scene& scene, const Camera& camera, const ShadingSettings& shading, int width, int height);
};

// A pixel to trace, in frame coordinates.
struct PixelCoord {
  uint16_t x;
  uint16_t y;
};

// Traces up to 16 pixels as one coherent packet and writes their linear RGB to out[i].
// Pixels need not be adjacent, but adjacent pixels (a 4x4 block) trace fastest.
// `surfaces`, if set, gets each pixel's SurfaceSample (not reusable where the pixel shows no
// opaque surface of a mesh: background, glass, a volume, the Lambert-only look).
void shade_packet(const TraceContext& ctx, const PixelCoord* pixels, int count, glm::vec3* out,
                  RayCounters& counters, SurfaceSample* surfaces = nullptr);

// Traces the 4x4 block at (x0, y0) (clipped to the frame) as one packet, writing `image`.
void shade_block(const TraceContext& ctx, int x0, int y0, ImageRGBf& image, RayCounters& counters);

// Radiance arriving along one ray (used for glass paths): opaque hits get direct light,
// shadow and ambient; glass hits recurse up to ctx.shading.bounces.
glm::vec3 trace_path(const TraceContext& ctx, const glm::vec3& origin, const glm::vec3& dir, int depth,
                     float weight, RayCounters& counters);

}  // namespace hardline
