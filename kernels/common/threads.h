#pragma once
// The worker-thread limit of a command: while the returned object lives, everything (BVH
// builds, tracing, display) runs on at most `threads` TBB threads; 0 or less: all cores.
// And thread names, so that top -H, perf sched and gdb tell a frame's thread from a helper.
#include <pthread.h>

#include <cstddef>
#include <memory>
#include <string>

#include <tbb/global_control.h>

namespace hardline {

inline std::unique_ptr<tbb::global_control> limit_threads(int threads) {
  if (threads <= 0) return nullptr;
  return std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
}

// Names the calling thread (Linux keeps 15 characters).
inline void name_this_thread(const std::string& name) {
  pthread_setname_np(pthread_self(), name.substr(0, 15).c_str());
}

}  // namespace hardline
