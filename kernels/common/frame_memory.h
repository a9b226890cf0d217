#pragma once
// Frame-sized buffers (images, sample sets, queues) come and go every frame. glibc serves
// blocks this large with fresh mmap'd pages and unmaps them on free, so every frame pays
// page faults and TLB shootdowns, which stall a frame by tens of milliseconds now and then.
// Called once at start by the programs that render against a deadline (serve, the deadline
// benchmark), it keeps such buffers in the heap for reuse instead.
#include <malloc.h>

namespace hardline {

inline void keep_frame_buffers_in_heap() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
}

}  // namespace hardline
