#pragma once
// The full-quality frame: every pixel traced, 16x16 tiles in parallel on all cores
// (oneTBB; the caller limits threads with tbb::global_control), 4x4 packets per tile.
#include "common/image.h"
#include "trace/trace_context.h"

namespace hardline {

constexpr int kTileSize = 16;
constexpr int kPacketSide = 4;

// Traces every pixel of ctx's frame into `image` (scene-linear), resizing it only when the
// size changed: a real-time caller reuses one framebuffer instead of faulting in a new one.
RayCounters render_full(const TraceContext& ctx, ImageRGBf& image);

// The frame with `spp` samples per pixel (TraceContext::sample_index 0 .. spp-1: stratified
// positions in each pixel, a box filter, and spp times the AO rays), their mean in `image`.
// One sample is render_full's image bit for bit.
RayCounters render_accumulated(const TraceContext& ctx, int spp, ImageRGBf& image);

// The tiles [first, end) of that frame (row-major, kTileSize square), into an image already of
// the frame's size: a caller that must let other work in between traces the frame in parts.
int full_frame_tiles(int width, int height);
RayCounters render_full_tiles(const TraceContext& ctx, ImageRGBf& image, int first, int end);

}  // namespace hardline
