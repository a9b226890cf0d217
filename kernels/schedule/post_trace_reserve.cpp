#include "schedule/post_trace_reserve.h"

#include <algorithm>
#include <stdexcept>

namespace hardline {

PostTraceReserve::PostTraceReserve(int64_t initial_ns, double margin) : initial_ns_(initial_ns), margin_(margin) {
  if (initial_ns < 0 || margin < 1.0) throw std::invalid_argument("post-trace reserve: needs initial >= 0, margin >= 1");
}

int64_t PostTraceReserve::reserve_ns() const {
  int64_t worst = count_ == 0 ? initial_ns_ : 0;
  for (size_t i = 0; i < std::min(count_, kWindow); ++i) worst = std::max(worst, recent_[i]);
  return int64_t(double(worst) * margin_);
}

void PostTraceReserve::record(int64_t measured_ns) {
  recent_[next_] = std::max<int64_t>(0, measured_ns);
  next_ = (next_ + 1) % kWindow;
  ++count_;
}

}  // namespace hardline
