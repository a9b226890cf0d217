#include "schedule/deadline_trace.h"

#include <algorithm>
#include <limits>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "trace/trace_pixels.h"

namespace hardline {

size_t claim_size(const DeadlineTraceOptions& options, int64_t to_stop_ns) {
  const size_t chunk = std::max<size_t>(1, options.chunk);
  if (!(options.worker_ns_per_ray > 0.0)) return chunk;
  const double fits = double(std::max<int64_t>(0, to_stop_ns)) / options.worker_ns_per_ray;
  if (!(fits < double(chunk))) return chunk;
  const size_t step = std::clamp<size_t>(options.claim_step, 1, chunk);
  return std::min(chunk, std::max<size_t>(1, size_t(std::ceil(fits / double(step)))) * step);
}

namespace {

// The next claim from the front of the queue: [start, start + n), n = 0 once it is all
// claimed. Sized by the time to the stop (claim_size); one that would straddle the start
// of the reduced-quality part (`split`) or the end of the skipping part (`skip_end`) ends
// there, so each claim is wholly one quality and skips wholly or not at all.
std::pair<size_t, size_t> claim(std::atomic<size_t>& cursor, size_t count, const DeadlineTraceOptions& options,
                                int64_t to_stop_ns, size_t split, size_t skip_end) {
  const size_t want = claim_size(options, to_stop_ns);
  size_t start = cursor.load();
  size_t n = 0;
  do {
    if (start >= count) return {start, 0};
    n = std::min(want, count - start);
    if (start < split && start + n > split) n = split - start;
    if (start < skip_end && start + n > skip_end) n = skip_end - start;
  } while (!cursor.compare_exchange_weak(start, start + n));
  return {start, n};
}

// The skip mask for the claim at `start` (null past DeadlineTraceOptions::skip_before).
const uint8_t* skip_for(const DeadlineTraceOptions& options, size_t start) {
  return options.skip && start < options.skip_before ? options.skip : nullptr;
}

// A crew helper's progress through its current chunk. The frame's thread and the helper
// hand the chunk over with compare-and-swap, so exactly one of "commit" and "drop" happens.
enum SlotState : int { kIdle, kClaiming, kTracing, kCommitting, kDropped };

struct Slot {
  std::atomic<int> state{kIdle};
  size_t start = 0, n = 0;  // the chunk, valid while kTracing
};

// Everything a helper touches. It is shared with the helpers, so a helper that wakes up
// after its chunk was dropped still finds its contexts and the scene (keep_alive) alive.
// The queue and the samples belong to the frame: a helper reads `pixels` only while
// kClaiming and writes `samples` only while kCommitting, states the frame waits out.
struct CrewTrace {
  TraceContext ctx;
  std::optional<TraceContext> reduced;
  size_t reduced_from;
  std::shared_ptr<const void> keep_alive;
  Clock clock;
  int64_t stop_ns;
  const std::atomic<int64_t>* yield_ns;
  DeadlineTraceOptions claims;  // only what sizes and filters the claims: chunk, worker_ns_per_ray, claim_step, skip
  std::function<void(int, size_t)> on_claim;
  const uint32_t* pixels;
  size_t count;
  SampleSet* samples;
  std::atomic<size_t> cursor;
  std::atomic<bool> closed{false};
  std::vector<Slot> slots;
  std::mutex merge;
  RayCounters rays;
  size_t chunks = 0;
  // A helper that stops (time up, queue claimed to the end) wakes the frame's thread, which
  // otherwise sleeps to the stop.
  std::mutex stopped_mutex;
  std::condition_variable stopped;

  CrewTrace(const TraceContext& c, const DeadlineTraceOptions& o, const Clock& clk, int64_t stop,
            const uint32_t* px, size_t begin, size_t n, SampleSet& s, int helpers)
      : ctx(c), reduced_from(o.reduced_from), keep_alive(o.keep_alive), clock(clk), stop_ns(stop),
        yield_ns(o.yield_ns), on_claim(o.on_claim), pixels(px), count(n), samples(&s), cursor(begin),
        slots(size_t(helpers) + 1) {
    if (o.reduced) reduced.emplace(*o.reduced);
    claims.chunk = o.chunk;
    claims.worker_ns_per_ray = o.worker_ns_per_ray;
    claims.claim_step = o.claim_step;
    claims.skip = o.skip;
    claims.skip_before = o.skip_before;
  }
  // The earlier of the stop and the yield to another frame.
  int64_t until() const {
    return yield_ns ? std::min(stop_ns, yield_ns->load(std::memory_order_relaxed)) : stop_ns;
  }
  bool time_up() const { return clock() >= until(); }
  const TraceContext& context_for(size_t start) const {
    return reduced && start >= reduced_from ? *reduced : ctx;
  }

  void help(int slot_index) {  // on a crew thread
    Slot& slot = slots[size_t(slot_index)];
    TracedChunk local;
    for (;;) {
      // Announce the claim before looking at `closed`: the frame sets `closed` before it
      // looks at the slots, so one of the two sees the other (both sequentially consistent).
      slot.state.store(kClaiming);
      if (closed.load()) break;
      const int64_t to_stop = until() - clock();
      if (to_stop <= 0) break;
      const auto [start, n] =
          claim(cursor, count, claims, to_stop, reduced ? reduced_from : SIZE_MAX, claims.skip ? claims.skip_before : 0);
      if (n == 0) break;
      if (start + n >= count) wake_frame();  // the queue is claimed to the end
      local.record = samples->keeps_surfaces();
      gather_chunk(pixels + start, n, ctx.width, local, skip_for(claims, start));
      slot.start = start;
      slot.n = n;
      slot.state.store(kTracing);
      if (on_claim) on_claim(slot_index, start);
      RayCounters rays_here;
      // A chunk dropped while it traces stops at its next packet: its core goes back to the
      // frame's reconstruction at once, not after the rest of a chunk nobody will commit.
      shade_chunk(context_for(start), local, rays_here,
                  [&slot] { return slot.state.load(std::memory_order_relaxed) == kTracing; });
      int expected = kTracing;
      if (!slot.state.compare_exchange_strong(expected, kCommitting)) return;  // dropped: touch nothing more
      commit_chunk(local, *samples);
      std::lock_guard<std::mutex> lock(merge);
      rays += rays_here;
      ++chunks;
    }
    slot.state.store(kIdle);
    wake_frame();
  }

  void wake_frame() {
    { std::lock_guard<std::mutex> lock(stopped_mutex); }  // not between the frame's check and its wait
    stopped.notify_all();
  }
};

DeadlineTraceResult trace_with_crew(const TraceContext& ctx, const uint32_t* pixels, size_t begin, size_t count,
                                    SampleSet& samples, const Clock& clock, int64_t stop_ns,
                                    const DeadlineTraceOptions& options) {
  TraceCrew& crew = *options.crew;
  auto job = std::make_shared<CrewTrace>(ctx, options, clock, stop_ns, pixels, begin, count, samples, crew.helpers());
  crew.start(std::make_shared<const TraceCrew::Work>([job](int slot) { job->help(slot); }));
  // The frame's thread only keeps time: were it to trace, its own descheduled chunk would
  // hold the frame as surely as a helper's. The helpers stop claiming at the clock on their
  // own, so it sleeps to the stop, woken early when a helper stops, and at most 1 ms at a
  // time, to see a yield moved earlier. (Looking every 100 us woke it 10,000 times a second,
  // each time taking a core from a helper.)
  {
    std::unique_lock<std::mutex> lock(job->stopped_mutex);
    while (!job->time_up() && job->cursor.load() < count) {
      const int64_t left = std::clamp<int64_t>(job->until() - clock(), 20'000, 1'000'000);
      job->stopped.wait_for(lock, std::chrono::nanoseconds(left));
    }
  }
  job->closed.store(true);
  crew.finish();
  // Wait for the helpers' chunks in flight, up to abandon_after_ns past the stop.
  DeadlineTraceResult result;
  // Saturating: a stop of "never" (INT64_MAX) waits for every chunk.
  const int64_t after = std::max<int64_t>(0, options.abandon_after_ns);
  const int64_t let_go = stop_ns > std::numeric_limits<int64_t>::max() - after ? std::numeric_limits<int64_t>::max()
                                                                               : stop_ns + after;
  for (size_t i = 1; i < job->slots.size(); ++i) {
    Slot& slot = job->slots[i];
    for (;;) {
      int state = slot.state.load();
      if (state == kIdle || state == kDropped) break;
      if (state == kTracing && clock() >= let_go) {
        if (slot.state.compare_exchange_strong(state, kDropped)) {
          result.abandoned.emplace_back(slot.start, slot.start + slot.n);
          break;
        }
        continue;  // it just finished: it is committing
      }
      // Sleep, not yield: the helper may be waiting for this very core, and a yield to a
      // nice 5 thread left it waiting for the rest of this thread's time slice (18 ms).
      std::this_thread::sleep_for(std::chrono::microseconds(20));
    }
  }
  std::sort(result.abandoned.begin(), result.abandoned.end());
  {
    std::lock_guard<std::mutex> lock(job->merge);
    result.rays = job->rays;
    result.chunks = job->chunks;
  }
  result.end = std::min(job->cursor.load(), count);
  result.stopped_ns = clock();
  return result;
}

}  // namespace

DeadlineTraceResult trace_until(const TraceContext& ctx, const uint32_t* pixels, size_t begin, size_t count,
                                SampleSet& samples, const Clock& clock, int64_t stop_ns,
                                const DeadlineTraceOptions& options) {
  if (options.crew && options.crew->helpers() > 0)
    return trace_with_crew(ctx, pixels, begin, count, samples, clock, stop_ns, options);
  const int workers = options.workers > 0 ? options.workers : tbb::this_task_arena::max_concurrency();
  std::atomic<size_t> cursor{begin};
  std::atomic<size_t> chunks{0};
  std::mutex merge;
  DeadlineTraceResult result;
  tbb::parallel_for(0, workers, [&](int) {
    RayCounters local;
    for (;;) {
      const int64_t now = clock();
      if (now >= stop_ns) break;  // the only exit before the queue ends: never late to get better
      const int64_t yield = options.yield_ns ? options.yield_ns->load(std::memory_order_relaxed) : stop_ns;
      if (now >= yield) break;
      const auto [start, n] = claim(cursor, count, options, std::min(stop_ns, yield) - now,
                                    options.reduced ? options.reduced_from : SIZE_MAX,
                                    options.skip ? options.skip_before : 0);
      if (n == 0) break;
      const bool reduced = options.reduced && start >= options.reduced_from;
      trace_chunk(reduced ? *options.reduced : ctx, pixels + start, n, samples, local, skip_for(options, start));
      chunks.fetch_add(1, std::memory_order_relaxed);
    }
    std::lock_guard<std::mutex> lock(merge);
    result.rays += local;
  });
  // Claims are contiguous from `begin`, and every claimed chunk was finished.
  result.end = std::min(cursor.load(), count);
  result.chunks = chunks.load();
  result.stopped_ns = clock();
  return result;
}

}  // namespace hardline
