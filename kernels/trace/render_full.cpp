#include "trace/render_full.h"

#include <algorithm>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

namespace hardline {

namespace {

void render_tile(const TraceContext& ctx, int tx0, int ty0, ImageRGBf& image, RayCounters& counters) {
  const int tx1 = std::min(tx0 + kTileSize, ctx.width), ty1 = std::min(ty0 + kTileSize, ctx.height);
  PixelCoord px[16];
  glm::vec3 out[16];
  for (int by = ty0; by < ty1; by += kPacketSide) {
    for (int bx = tx0; bx < tx1; bx += kPacketSide) {
      int n = 0;
      for (int y = by; y < std::min(by + kPacketSide, ty1); ++y)
        for (int x = bx; x < std::min(bx + kPacketSide, tx1); ++x) px[n++] = {uint16_t(x), uint16_t(y)};
      shade_packet(ctx, px, n, out, counters);
      for (int i = 0; i < n; ++i) {
        float* dst = image.pixel(px[i].x, px[i].y);
        dst[0] = out[i].x; dst[1] = out[i].y; dst[2] = out[i].z;
      }
    }
  }
}

}  // namespace

RayCounters render_full(const TraceContext& ctx, ImageRGBf& image) {
  if (image.width != ctx.width || image.height != ctx.height) image = ImageRGBf(ctx.width, ctx.height);
  const int tiles_x = (ctx.width + kTileSize - 1) / kTileSize;
  const int tiles_y = (ctx.height + kTileSize - 1) / kTileSize;
  tbb::combinable<RayCounters> counters;
  tbb::parallel_for(tbb::blocked_range<int>(0, tiles_x * tiles_y), [&](const tbb::blocked_range<int>& r) {
    RayCounters& local = counters.local();
    for (int t = r.begin(); t != r.end(); ++t)
      render_tile(ctx, (t % tiles_x) * kTileSize, (t / tiles_x) * kTileSize, image, local);
  });
  RayCounters total;
  counters.combine_each([&](const RayCounters& c) { total += c; });
  return total;
}

}  // namespace hardline
