#include "trace/render_full.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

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

RayCounters render_accumulated(const TraceContext& ctx, int spp, ImageRGBf& image) {
  if (spp < 1 || spp > 65536) throw std::invalid_argument("samples per pixel must be in [1, 65536], got " + std::to_string(spp));
  RayCounters rays = render_full(ctx, image);
  if (spp == 1) return rays;
  std::vector<double> sum(image.rgb.begin(), image.rgb.end());  // exact to well past 65536 samples
  TraceContext pass_ctx = ctx;
  ImageRGBf pass;
  for (int k = 1; k < spp; ++k) {
    pass_ctx.sample_index = uint32_t(k);
    rays += render_full(pass_ctx, pass);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, sum.size(), 1 << 16), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i < r.end(); ++i) sum[i] += double(pass.rgb[i]);
    });
  }
  for (size_t i = 0; i < sum.size(); ++i) image.rgb[i] = float(sum[i] / double(spp));
  return rays;
}

}  // namespace hardline
