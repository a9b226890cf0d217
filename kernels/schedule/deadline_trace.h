#pragma once
// Tracing under a hard budget (paper §5): every worker claims small chunks from the front
// of the ray queue and stops claiming once the clock passes `stop_ns`, so the overshoot is
// bounded by one chunk per worker. The claim is one atomic add on a shared cursor, not work
// stealing: it keeps the strict priority order the queue encodes, which stealing (each
// worker popping its own range from the back) would break.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include "reconstruct/sample_set.h"
#include "schedule/frame_clock.h"
#include "schedule/trace_crew.h"
#include "trace/trace_context.h"

namespace hardline {

struct DeadlineTraceOptions {
  size_t chunk = 128;  // rays per claim away from the stop; 128 SciVis rays are ~0.3-0.6 ms on a core here
  // Claims that end at the stop: with the time one worker takes per ray, a claim near the
  // stop takes what that worker traces by then by this estimate, rounded up to whole steps of
  // `claim_step` (16: one packet), so the last claims end about at the stop, not up to a
  // whole chunk past it. 0: whole chunks to the end. (FrameSession sets it from its frames.)
  double worker_ns_per_ray = 0.0;
  size_t claim_step = 16;
  int workers = 0;     // 0: one per TBB thread of the current arena
  // Another frame's latest start (FrameScheduler): stop claiming then too, so the frame
  // waiting behind this one keeps the time its own deadline needs. Null: no one waits.
  const std::atomic<int64_t>* yield_ns = nullptr;
  // Per-ray quality lowered by priority (paper §3): chunks that start at queue position
  // `reduced_from` or later trace with `reduced` (a coarser volume step, fewer AO samples);
  // no claim straddles it.
  const TraceContext* reduced = nullptr;
  size_t reduced_from = SIZE_MAX;
  // Sample reuse: claims before queue position `skip_before` leave out the pixels p with
  // skip[p] != 0 (SampleSet::reused: shown from an earlier frame); the positions after it
  // (a still view tracing its reused pixels again) trace every pixel. No claim straddles it.
  const uint8_t* skip = nullptr;
  size_t skip_before = 0;
  // Stall tolerance: with a crew, the crew's threads trace and the calling thread only keeps
  // time; it does not join them. A chunk still in flight `abandon_after_ns` after the stop
  // (the OS descheduled its helper) is dropped and reported in `abandoned`, to queue again;
  // its helper stops at its next packet. `keep_alive` owns what `ctx` refers to (the scene),
  // for a helper that wakes up later. The claims near the stop are sized to end at it, so a
  // chunk 0.3 ms past it is a stalled one; every frame's reserve pays for this wait at its
  // 99.9th percentile (with 1 ms, p99 0.63-0.67 ms past the stop on the Buddha at 60 fps;
  // with 0.3 ms, 0.36-0.37 ms).
  TraceCrew* crew = nullptr;
  std::shared_ptr<const void> keep_alive;
  int64_t abandon_after_ns = 300'000;
  // Tests: called on a crew helper after it claims [start, start + n), before tracing it.
  std::function<void(int slot, size_t start)> on_claim;
};

struct DeadlineTraceResult {
  size_t end = 0;          // queue position reached: [begin, end) is traced
  size_t chunks = 0;
  RayCounters rays;
  int64_t stopped_ns = 0;  // clock when the last worker finished (or was let go)
  // Queue ranges [first, second) inside [begin, end) that were claimed but dropped: not traced.
  std::vector<std::pair<size_t, size_t>> abandoned;
};

// How many rays a worker claims with `to_stop_ns` left (DeadlineTraceOptions::worker_ns_per_ray):
// from claim_step to chunk.
size_t claim_size(const DeadlineTraceOptions& options, int64_t to_stop_ns);

// Traces pixels[begin, count) in order until the clock passes `stop_ns` or the queue ends.
DeadlineTraceResult trace_until(const TraceContext& ctx, const uint32_t* pixels, size_t begin, size_t count,
                                SampleSet& samples, const Clock& clock, int64_t stop_ns,
                                const DeadlineTraceOptions& options = {});

}  // namespace hardline
