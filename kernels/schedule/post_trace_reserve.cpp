#include "schedule/post_trace_reserve.h"

#include <algorithm>
#include <stdexcept>

namespace hardline {

PostTraceReserve::PostTraceReserve(int64_t initial_ns, double margin) : initial_ns_(initial_ns), margin_(margin) {
  if (initial_ns < 0 || margin < 1.0) throw std::invalid_argument("post-trace reserve: needs initial >= 0, margin >= 1");
}

int64_t PostTraceReserve::reserve_ns() const {
  const size_t n = std::min(count_, kWindow);
  const double margin = count_ < kSettled ? std::max(margin_, kStartMargin) : margin_;
  if (n == 0) return int64_t(double(initial_ns_) * margin);
  // The second worst: one cold or descheduled frame alone does not shrink the budget of the
  // next thousand; two do. One hiccup often hits two frames in a row (the one it stalled and
  // the next, planned behind it), so the second worst is looked for away from the worst.
  size_t worst = 0;
  for (size_t i = 1; i < n; ++i)
    if (recent_[i] > recent_[worst]) worst = i;
  const int64_t first = recent_[worst];
  int64_t second = 0;
  bool found = false;
  const bool wrapped = count_ > kWindow;  // the ring's first and last slots are neighbours
  for (size_t i = 0; i < n; ++i) {
    const size_t d = i > worst ? i - worst : worst - i;
    if (i == worst || (n > 3 && std::min(d, wrapped ? n - d : d) <= 1)) continue;
    if (!found || recent_[i] > second) second = recent_[i];
    found = true;
  }
  return int64_t(double(n >= 2 ? second : first) * margin);
}

void PostTraceReserve::record(int64_t measured_ns) {
  recent_[next_] = std::max<int64_t>(0, measured_ns);
  next_ = (next_ + 1) % kWindow;
  ++count_;
}

}  // namespace hardline
