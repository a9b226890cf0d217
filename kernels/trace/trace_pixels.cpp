#include "trace/trace_pixels.h"

#include <algorithm>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

namespace hardline {

void trace_chunk(const TraceContext& ctx, const uint32_t* pixels, size_t count, SampleSet& samples,
                 RayCounters& counters) {
  const uint32_t w = uint32_t(ctx.width);
  for (size_t begin = 0; begin < count; begin += kTraceChunk) {
    const size_t n = std::min(kTraceChunk, count - begin);
    PixelCoord order[kTraceChunk];
    for (size_t i = 0; i < n; ++i) {
      const uint32_t p = pixels[begin + i];
      order[i] = {uint16_t(p % w), uint16_t(p / w)};
    }
    // 4x4 blocks in scan order, so pixels of one block share a packet.
    std::sort(order, order + n, [](PixelCoord a, PixelCoord b) {
      const uint32_t ka = (uint32_t(a.y >> 2) << 16) | uint32_t(a.x >> 2), kb = (uint32_t(b.y >> 2) << 16) | uint32_t(b.x >> 2);
      return ka < kb;
    });
    glm::vec3 out[16];
    for (size_t i = 0; i < n; i += 16) {
      const int m = int(std::min<size_t>(16, n - i));
      shade_packet(ctx, order + i, m, out, counters);
      for (int k = 0; k < m; ++k) {
        const float rgb[3] = {out[k].x, out[k].y, out[k].z};
        samples.set(order[i + size_t(k)].x, order[i + size_t(k)].y, rgb, SampleState::Traced);
      }
    }
  }
}

void gather_chunk(const uint32_t* pixels, size_t count, int width, TracedChunk& chunk) {
  const uint32_t w = uint32_t(width);
  chunk.pixels.resize(count);
  for (size_t i = 0; i < count; ++i) chunk.pixels[i] = {uint16_t(pixels[i] % w), uint16_t(pixels[i] / w)};
  // 4x4 blocks in scan order within each kTraceChunk run, as trace_chunk orders them.
  for (size_t begin = 0; begin < count; begin += kTraceChunk)
    std::sort(chunk.pixels.begin() + std::ptrdiff_t(begin),
              chunk.pixels.begin() + std::ptrdiff_t(std::min(count, begin + kTraceChunk)), [](PixelCoord a, PixelCoord b) {
                const uint32_t ka = (uint32_t(a.y >> 2) << 16) | uint32_t(a.x >> 2);
                const uint32_t kb = (uint32_t(b.y >> 2) << 16) | uint32_t(b.x >> 2);
                return ka < kb;
              });
}

void shade_chunk(const TraceContext& ctx, TracedChunk& chunk, RayCounters& counters) {
  const size_t n = chunk.pixels.size();
  chunk.rgb.resize(n);
  for (size_t i = 0; i < n; i += 16) {
    // Packets never straddle a kTraceChunk run, so they match trace_chunk's bit for bit.
    const size_t run_end = std::min(n, (i / kTraceChunk + 1) * kTraceChunk);
    shade_packet(ctx, chunk.pixels.data() + i, int(std::min<size_t>(16, run_end - i)), chunk.rgb.data() + i, counters);
  }
}

void commit_chunk(const TracedChunk& chunk, SampleSet& samples) {
  for (size_t i = 0; i < chunk.pixels.size(); ++i) {
    const float rgb[3] = {chunk.rgb[i].x, chunk.rgb[i].y, chunk.rgb[i].z};
    samples.set(chunk.pixels[i].x, chunk.pixels[i].y, rgb, SampleState::Traced);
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
