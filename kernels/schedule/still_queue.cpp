#include "schedule/still_queue.h"

#include <algorithm>

namespace hardline {

std::optional<StillQueue::Ticket> StillQueue::admit(int64_t now_ns, int64_t due_ns, double least_ns, double hold_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  const Ticket mine = waiting_.emplace(due_ns, Still{least_ns, hold_ns});
  for (auto it = waiting_.begin(); it != waiting_.end(); ++it)
    if (!fits_locked(now_ns, it)) {
      waiting_.erase(mine);
      return std::nullopt;
    }
  return mine;
}

bool StillQueue::fits_locked(int64_t now_ns, Ticket still) const {
  double ahead = still->second.least_ns, blocking = 0.0;
  for (auto it = waiting_.begin(); it != waiting_.end(); ++it) {
    if (it == still) continue;
    if (it->first <= still->first) ahead += it->second.hold_ns;
    else blocking = std::max(blocking, it->second.hold_ns);
  }
  return double(now_ns) + ahead + blocking <= double(still->first);
}

void StillQueue::release(Ticket ticket) {
  std::lock_guard<std::mutex> lock(mutex_);
  waiting_.erase(ticket);
}

size_t StillQueue::waiting() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return waiting_.size();
}

}  // namespace hardline
