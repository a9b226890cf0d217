#pragma once
// The worker-thread limit of a command: while the returned object lives, everything (BVH
// builds, tracing, display) runs on at most `threads` TBB threads; 0 or less: all cores.
#include <cstddef>
#include <memory>

#include <tbb/global_control.h>

namespace hardline {

inline std::unique_ptr<tbb::global_control> limit_threads(int threads) {
  if (threads <= 0) return nullptr;
  return std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
}

}  // namespace hardline
