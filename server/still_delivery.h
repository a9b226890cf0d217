#pragma once
// How long a still's answer takes to leave once its frame is done (the response handed to
// the network thread and written to the socket), so the frame can end that much before the
// deadline the client counts to its last byte. Per encoding (a PNG is several times a JPEG's
// bytes): the recent slow answers, each write's time or the last figure decayed by kDecay,
// whichever is more, over a floor for the request's way in, which the server cannot time.
// Thread-safe.
#include <algorithm>
#include <array>
#include <cstdint>
#include <mutex>

namespace hardline {

class StillDelivery {
 public:
  static constexpr double kDecay = 0.99;          // per answer: about the slowest of the last hundred
  static constexpr int64_t kFloorNs = 300'000;    // the request's way in (loopback: a wake-up)
  static constexpr int64_t kMaxNs = 20'000'000;   // a stalled client's write says nothing of the next

  // `png`: which encoding the answer carried; `ns`: frame done to the last byte written.
  void record(bool png, int64_t ns) {
    std::lock_guard<std::mutex> lock(mutex_);
    double& v = recent_[png ? 1 : 0];
    v = std::max(double(std::clamp<int64_t>(ns, 0, kMaxNs)), kDecay * v);
  }
  // What to keep free of the frame before the deadline, in ms.
  double reserve_ms(bool png) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return (double(kFloorNs) + recent_[png ? 1 : 0]) / 1e6;
  }

 private:
  mutable std::mutex mutex_;
  std::array<double, 2> recent_{};
};

}  // namespace hardline
