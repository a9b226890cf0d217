#pragma once
// Several sessions on one machine (DESIGN.md "Deadline accounting"): frames run one at a
// time on all cores, earliest due first (EDF), so a frame's budget is the time really left
// before its deadline; and admission control refuses a session the machine cannot serve at
// its rate and a minimum quality, instead of letting every session miss.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <future>
#include <map>
#include <mutex>
#include <queue>
#include <string>
#include <thread>
#include <vector>

#include "schedule/frame_clock.h"
#include "schedule/frame_session.h"

namespace hardline {

// What one session asks of the machine.
struct SessionDemand {
  int width = 1024, height = 768;
  double fps = 30.0;
  double deadline_ms = 33.3;
  double min_ray_fraction = 0.01;  // the least a frame may trace and still be worth sending
};

// Per-frame cost of a session as the machine measures it: fixed per-pixel work (lines,
// feature buffer, queue, reconstruction, display, encoding) plus the minimum rays.
struct CostModel {
  double fixed_ns_per_pixel = 20.0;
  double ns_per_ray = 150.0;       // a SciVis pixel (primary + shadow + AO) on all cores
  double utilization = 0.85;       // share of the machine admission may hand out

  double frame_ns(const SessionDemand& d) const;
};

struct AdmissionDecision {
  bool admitted = false;
  std::string reason;   // why not, in words a user can act on
  double load = 0.0;    // machine share in use after the decision
};

class AdmissionControl {
 public:
  explicit AdmissionControl(CostModel model = {}) : model_(model) {}
  AdmissionDecision admit(uint64_t session, const SessionDemand& demand);
  void release(uint64_t session);
  double load() const;
  void set_model(const CostModel& model);
  CostModel model() const;

 private:
  mutable std::mutex mutex_;
  CostModel model_;
  std::map<uint64_t, SessionDemand> admitted_;
  double load_locked() const;
};

// Runs jobs one at a time on a worker thread, earliest due first.
class FrameScheduler {
 public:
  explicit FrameScheduler(Clock clock = steady_clock_source());
  ~FrameScheduler();
  FrameScheduler(const FrameScheduler&) = delete;
  FrameScheduler& operator=(const FrameScheduler&) = delete;

  // Queues `job` to run when it is the earliest due; the future carries its exception.
  std::future<void> submit(int64_t due_ns, std::function<void()> job);
  // A frame of `session` (which the caller keeps alive until the future is ready).
  std::future<RenderedFrame> submit_frame(FrameSession& session, const FrameRequest& request);
  size_t pending() const;
  void stop();  // finishes the running job, fails the queued ones

 private:
  struct Job {
    int64_t due_ns;
    uint64_t seq;  // FIFO among equal due times
    std::function<void()> run;
    std::shared_ptr<std::promise<void>> done;
    bool operator>(const Job& o) const { return due_ns != o.due_ns ? due_ns > o.due_ns : seq > o.seq; }
  };
  void loop();

  Clock clock_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::priority_queue<Job, std::vector<Job>, std::greater<Job>> jobs_;
  uint64_t seq_ = 0;
  bool stopping_ = false;
  std::thread worker_;
};

}  // namespace hardline
