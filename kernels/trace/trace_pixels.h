#pragma once
// Traces a chosen set of pixels (an adaptive frame's rays) into a SampleSet, in parallel
// chunks; each chunk is ordered by 4x4 block first so its packets stay as coherent as the
// set allows.
#include <cstddef>
#include <cstdint>

#include "reconstruct/sample_set.h"
#include "trace/trace_context.h"

namespace hardline {

constexpr size_t kTraceChunk = 256;  // rays a worker claims at once

// pixels: y * width + x. Marks each traced pixel SampleState::Traced in `samples`.
RayCounters trace_pixels(const TraceContext& ctx, const uint32_t* pixels, size_t count, SampleSet& samples);

// One chunk, on the calling thread (the building block of the deadline scheduler).
void trace_chunk(const TraceContext& ctx, const uint32_t* pixels, size_t count, SampleSet& samples,
                 RayCounters& counters);

}  // namespace hardline
