#include "trace/render_full.h"

#include <algorithm>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

namespace hardline {

namespace {

void render_tile(const TraceContext& ctx, int tx0, int ty0, ImageRGBf& image, RayCounters& counters) {
  const int tx1 = std::min(tx0 + kTileSize, ctx.width), ty1 = std::min(ty0 + kTileSize, ctx.height);
  for (int by = ty0; by < ty1; by += kPacketSide)
    for (int bx = tx0; bx < tx1; bx += kPacketSide) shade_block(ctx, bx, by, image, counters);
}

}  // namespace

int full_frame_tiles(int width, int height) {
  return ((width + kTileSize - 1) / kTileSize) * ((height + kTileSize - 1) / kTileSize);
}

RayCounters render_full_tiles(const TraceContext& ctx, ImageRGBf& image, int first, int end) {
  const int tiles_x = (ctx.width + kTileSize - 1) / kTileSize;
  tbb::combinable<RayCounters> counters;
  tbb::parallel_for(tbb::blocked_range<int>(first, end), [&](const tbb::blocked_range<int>& r) {
    RayCounters& local = counters.local();
    for (int t = r.begin(); t != r.end(); ++t)
      render_tile(ctx, (t % tiles_x) * kTileSize, (t / tiles_x) * kTileSize, image, local);
  });
  RayCounters total;
  counters.combine_each([&](const RayCounters& c) { total += c; });
  return total;
}

RayCounters render_full(const TraceContext& ctx, ImageRGBf& image) {
  if (image.width != ctx.width || image.height != ctx.height) image = ImageRGBf(ctx.width, ctx.height);
  return render_full_tiles(ctx, image, 0, full_frame_tiles(ctx.width, ctx.height));
}

}  // namespace hardline
