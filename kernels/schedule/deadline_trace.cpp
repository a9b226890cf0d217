#include "schedule/deadline_trace.h"

#include <algorithm>
#include <atomic>
#include <mutex>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "trace/trace_pixels.h"

namespace hardline {

DeadlineTraceResult trace_until(const TraceContext& ctx, const uint32_t* pixels, size_t begin, size_t count,
                                SampleSet& samples, const Clock& clock, int64_t stop_ns,
                                const DeadlineTraceOptions& options) {
  const size_t chunk = std::max<size_t>(1, options.chunk);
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
      if (options.yield_ns && now >= options.yield_ns->load(std::memory_order_relaxed)) break;
      const size_t start = cursor.fetch_add(chunk, std::memory_order_relaxed);
      if (start >= count) break;
      const size_t n = std::min(chunk, count - start);
      const bool reduced = options.reduced && start >= options.reduced_from;
      trace_chunk(reduced ? *options.reduced : ctx, pixels + start, n, samples, local);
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
