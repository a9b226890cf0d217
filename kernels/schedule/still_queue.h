#pragma once
// Admission of stills with deadlines (docs/design.md "Deadline accounting"): frames run one at a
// time, earliest due first, so a still fits only if its own least frame, after what every
// still due no later holds the machine for, and after the longest hold of one due later
// (a plan or post-trace already running is not cut short: non-preemptive EDF's blocking
// term), ends before its due time; and only if every still admitted before it still fits
// the same way with it ahead (one due sooner runs first). A still that does not fit is
// refused at once (to be retried), never answered late.
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>

namespace hardline {

class StillQueue {
 public:
  struct Still {
    double least_ns, hold_ns;
  };
  using Ticket = std::multimap<int64_t, Still>::iterator;
  // `least_ns`: this still's least frame (its own trace gives way to its reserve);
  // `hold_ns`: what it holds the machine for, as the stills after it see it. Nothing when
  // it does not fit; else a ticket to release() when its frame is done.
  std::optional<Ticket> admit(int64_t now_ns, int64_t due_ns, double least_ns, double hold_ns);
  void release(Ticket ticket);
  size_t waiting() const;

 private:
  mutable std::mutex mutex_;
  std::multimap<int64_t, Still> waiting_;  // by due time, the stills admitted
  bool fits_locked(int64_t now_ns, Ticket still) const;
};

}  // namespace hardline
