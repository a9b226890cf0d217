#include "trace/trace_pixels.h"

#include <algorithm>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

namespace hardline {

void trace_chunk(const TraceContext& ctx, const uint32_t* pixels, size_t count, SampleSet& samples,
                 RayCounters& counters, const uint8_t* skip) {
  TracedChunk chunk;
  chunk.record = samples.keeps_surfaces();
  gather_chunk(pixels, count, ctx.width, chunk, skip);
  shade_chunk(ctx, chunk, counters);
  commit_chunk(chunk, samples);
}

void gather_chunk(const uint32_t* pixels, size_t count, int width, TracedChunk& chunk, const uint8_t* skip) {
  const uint32_t w = uint32_t(width);
  chunk.pixels.resize(count);
  size_t n = 0;
  for (size_t i = 0; i < count; ++i)
    if (!skip || !skip[pixels[i]]) chunk.pixels[n++] = {uint16_t(pixels[i] % w), uint16_t(pixels[i] / w)};
  chunk.pixels.resize(n);
  count = n;
  // 4x4 blocks in scan order within each kTraceChunk run, so pixels of one block share a packet.
  for (size_t begin = 0; begin < count; begin += kTraceChunk)
    std::sort(chunk.pixels.begin() + std::ptrdiff_t(begin),
              chunk.pixels.begin() + std::ptrdiff_t(std::min(count, begin + kTraceChunk)), [](PixelCoord a, PixelCoord b) {
                const uint32_t ka = (uint32_t(a.y >> 2) << 16) | uint32_t(a.x >> 2);
                const uint32_t kb = (uint32_t(b.y >> 2) << 16) | uint32_t(b.x >> 2);
                return ka < kb;
              });
}

size_t shade_chunk(const TraceContext& ctx, TracedChunk& chunk, RayCounters& counters,
                   const std::function<bool()>& keep_going) {
  const size_t n = chunk.pixels.size();
  chunk.rgb.resize(n);
  if (chunk.record) chunk.surfaces.resize(n);
  for (size_t i = 0; i < n; i += 16) {
    if (keep_going && !keep_going()) return i;
    // Packets stay inside one sorted kTraceChunk run (its blocks are what share a packet).
    const size_t run_end = std::min(n, (i / kTraceChunk + 1) * kTraceChunk);
    shade_packet(ctx, chunk.pixels.data() + i, int(std::min<size_t>(16, run_end - i)), chunk.rgb.data() + i, counters,
                 chunk.record ? chunk.surfaces.data() + i : nullptr);
  }
  return n;
}

void commit_chunk(const TracedChunk& chunk, SampleSet& samples) {
  for (size_t i = 0; i < chunk.pixels.size(); ++i) {
    const float rgb[3] = {chunk.rgb[i].x, chunk.rgb[i].y, chunk.rgb[i].z};
    samples.set(chunk.pixels[i].x, chunk.pixels[i].y, rgb, SampleState::Traced);
  }
  if (!samples.keeps_surfaces()) return;
  const size_t w = size_t(samples.width());
  for (size_t i = 0; i < chunk.pixels.size(); ++i) {
    const size_t p = size_t(chunk.pixels[i].y) * w + chunk.pixels[i].x;
    samples.surfaces[p] = chunk.record ? chunk.surfaces[i] : SurfaceSample{};
    samples.reused[p] = 0;
  }
}

RayCounters trace_pixels(const TraceContext& ctx, const uint32_t* pixels, size_t count, SampleSet& samples) {
  tbb::combinable<RayCounters> counters;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count, kTraceChunk), [&](const tbb::blocked_range<size_t>& r) {
    trace_chunk(ctx, pixels + r.begin(), r.size(), samples, counters.local());
  });
  RayCounters total;
  counters.combine_each([&](const RayCounters& c) { total += c; });
  return total;
}

}  // namespace hardline
