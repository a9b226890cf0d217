#include "schedule/still_queue.h"

#include <algorithm>

namespace hardline {

std::optional<StillQueue::Ticket> StillQueue::admit(int64_t now_ns, int64_t due_ns, double least_ns, double hold_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  double ahead = least_ns, blocking = 0.0;
  for (const auto& [due, hold] : waiting_) {
    if (due <= due_ns) ahead += hold;
    else blocking = std::max(blocking, hold);
  }
  if (double(now_ns) + ahead + blocking > double(due_ns)) return std::nullopt;
  return waiting_.emplace(due_ns, hold_ns);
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
