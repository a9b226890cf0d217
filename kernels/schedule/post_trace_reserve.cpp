#include "schedule/post_trace_reserve.h"

#include <algorithm>
#include <optional>
#include <stdexcept>
#include <vector>

namespace hardline {

PostTraceReserve::PostTraceReserve(int64_t initial_ns, double margin, int64_t min_margin_ns)
    : initial_ns_(initial_ns), margin_(margin), min_margin_ns_(min_margin_ns) {
  if (initial_ns < 0 || !(margin >= 0.0) || min_margin_ns < 0)
    throw std::invalid_argument("post-trace reserve: needs initial >= 0, margin >= 0, min margin >= 0");
  update();
}

void PostTraceReserve::update() {
  const Spread s = compute_spread();
  bound_ns_ = s.bound;
  const double share = count_ < kSettled ? std::max(margin_, kStartMargin) : margin_;
  reserve_ns_ = s.bound + std::max(int64_t(share * double(s.median)), min_margin_ns_);
}

PostTraceReserve::Spread PostTraceReserve::compute_spread() const {
  const size_t n = std::min(count_, kWindow);
  if (n == 0) return {initial_ns_, initial_ns_};
  size_t worst = 0;
  for (size_t i = 1; i < n; ++i)
    if (recent_[i] > recent_[worst]) worst = i;
  if (n == 1) return {recent_[worst], recent_[worst]};
  // The worst one's hiccup: its neighbours in time (the frame it stalled and the next,
  // planned behind it), and around them every frame above kHiccup x the median.
  std::vector<int64_t> sorted(recent_.begin(), recent_.begin() + std::ptrdiff_t(n));
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(n / 2), sorted.end());
  const int64_t median = sorted[n / 2];
  const double high = kHiccup * double(median);
  // Neighbours in time: the ring wraps once full, but its newest and oldest slots do not touch.
  const bool full = count_ >= kWindow;
  auto step = [&](size_t i, int dir) -> std::optional<size_t> {
    if (dir > 0) {
      const size_t j = i + 1 < n ? i + 1 : 0;
      if ((!full && i + 1 >= n) || (full && j == next_)) return std::nullopt;
      return j;
    }
    if ((!full && i == 0) || (full && i == next_)) return std::nullopt;
    return i > 0 ? i - 1 : n - 1;
  };
  std::vector<bool> hiccup(n, false);
  hiccup[worst] = true;
  if (n > 3) {
    for (int dir : {-1, 1}) {
      std::optional<size_t> i = step(worst, dir);
      for (size_t k = 0; i && !hiccup[*i]; ++k, i = step(*i, dir)) {
        if (k > 0 && double(recent_[*i]) <= high) break;  // the direct neighbour always belongs
        hiccup[*i] = true;
      }
    }
  }
  int64_t second = -1;
  for (size_t i = 0; i < n; ++i)
    if (!hiccup[i]) second = std::max(second, recent_[i]);
  if (second < 0) second = recent_[worst];  // the whole window is one hiccup
  return {second, median};
}

void PostTraceReserve::set_margins(double margin, int64_t min_margin_ns) {
  if (!(margin >= 0.0) || min_margin_ns < 0)
    throw std::invalid_argument("post-trace reserve: needs margin >= 0, min margin >= 0");
  margin_ = margin;
  min_margin_ns_ = min_margin_ns;
  update();
}

void PostTraceReserve::record(int64_t measured_ns) {
  recent_[next_] = std::max<int64_t>(0, measured_ns);
  next_ = (next_ + 1) % kWindow;
  ++count_;
  update();
}

}  // namespace hardline
