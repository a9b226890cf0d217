#pragma once
// Server-wide counters for GET /metrics (Prometheus text format 0.0.4).
#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "scene_registry.h"

namespace hardline {

class Metrics {
 public:
  // Upper bounds of the frame-time histogram, milliseconds (+Inf is implicit).
  static constexpr std::array<double, 14> kBucketsMs{{1, 2, 5, 10, 16, 20, 25, 33, 50, 66, 100, 250, 500, 1000}};

  // A frame handed to the socket (kind "stream") or returned over HTTP (kind "still").
  void frame(bool stream, double frame_ms, bool late, uint64_t rays, uint64_t bytes);
  void http_request(int status);
  void session_opened() { ++sessions_active_; ++sessions_total_; }
  void session_closed() { --sessions_active_; }
  void session_refused() { ++sessions_refused_; }
  void session_error() { ++session_errors_; }
  void frame_skipped() { ++frames_skipped_; }
  int64_t sessions_active() const { return sessions_active_.load(); }

  std::string prometheus(const std::vector<SceneListing>& scenes) const;

 private:
  struct Frames {
    uint64_t count = 0, late = 0, rays = 0, bytes = 0;
    double sum_ms = 0;
    std::array<uint64_t, kBucketsMs.size()> buckets{};
  };
  mutable std::mutex mutex_;
  Frames stream_, still_;
  std::vector<std::pair<int, uint64_t>> http_;  // status -> count
  std::atomic<int64_t> sessions_active_{0};
  std::atomic<uint64_t> sessions_total_{0}, sessions_refused_{0}, session_errors_{0}, frames_skipped_{0};
};

}  // namespace hardline
