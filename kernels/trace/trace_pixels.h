#pragma once
// Traces a chosen set of pixels (an adaptive frame's rays) into a SampleSet, in parallel
// chunks; each chunk is ordered by 4x4 block first so its packets stay as coherent as the
// set allows.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include <glm/vec3.hpp>

#include "reconstruct/sample_set.h"
#include "trace/trace_context.h"

namespace hardline {

constexpr size_t kTraceChunk = 256;  // rays a worker claims at once

// pixels: y * width + x. Marks each traced pixel SampleState::Traced in `samples`.
RayCounters trace_pixels(const TraceContext& ctx, const uint32_t* pixels, size_t count, SampleSet& samples);

// One chunk, on the calling thread (the building block of the deadline scheduler):
// gather_chunk, shade_chunk and commit_chunk in a row.
void trace_chunk(const TraceContext& ctx, const uint32_t* pixels, size_t count, SampleSet& samples,
                 RayCounters& counters, const uint8_t* skip = nullptr);

// The same in three steps that share nothing while tracing, for a worker whose chunk may be
// dropped (schedule/deadline_trace.h): gather copies the pixels (in packet order), shade
// traces them into the chunk's own colours, commit writes them to the samples.
struct TracedChunk {
  std::vector<PixelCoord> pixels;
  std::vector<glm::vec3> rgb;
  std::vector<SurfaceSample> surfaces;  // kept when the samples keep them (SampleSet::surfaces)
  bool record = false;
};
// `skip`, if set, leaves out the pixels p with skip[p] != 0 (samples reused from an earlier
// frame, which a new view's first pass does not trace again).
void gather_chunk(const uint32_t* pixels, size_t count, int width, TracedChunk& chunk, const uint8_t* skip = nullptr);
// `keep_going`, if set, is asked before each packet: a chunk its owner no longer wants (a
// dropped one) stops within one packet instead of taking a core from the frame's next work.
// Returns the pixels shaded; a chunk stopped early is incomplete and must not be committed.
size_t shade_chunk(const TraceContext& ctx, TracedChunk& chunk, RayCounters& counters,
                   const std::function<bool()>& keep_going = {});
// Writes the colours, and where the samples keep surfaces, the surfaces (a pixel traced
// again is no longer reused).
void commit_chunk(const TracedChunk& chunk, SampleSet& samples);

}  // namespace hardline
