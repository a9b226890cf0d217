#pragma once
// Several sessions on one machine (docs/design.md "Deadline accounting"): frames run one at a
// time on all cores, earliest due first (EDF), so a frame's budget is the time really left
// before its deadline; and admission control refuses a session the machine cannot serve at
// its rate and a minimum quality, instead of letting every session miss.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <future>
#include <atomic>
#include <map>
#include <set>
#include <mutex>
#include <queue>
#include <string>
#include <thread>
#include <vector>

#include "schedule/frame_clock.h"
#include "schedule/frame_session.h"
#include "schedule/trace_crew.h"

namespace hardline {

// What a new view costs outside tracing, per pixel, by the feature-buffer scale it plans at:
// a session plans at the scale its deadline affords (choose_plan_scale), so what it costs the
// machine depends on its deadline, not only on its size (640x480 bunny: 11.6 ms planned at
// 1/2, 2.1 ms at 1/8).
struct FixedCosts {
  std::map<int, double> plan_ns_per_pixel;  // by plan scale (2, 4, 8); empty: not measured
  double post_ns_per_pixel = 0.0;           // reconstruction, display transform, encoding

  // Plan and post at the scale a width x height frame with `deadline_ms` plans at, from
  // `requested` (the request's finest) on, by the rule FrameSession follows; 0 when empty.
  double ns_per_pixel(int width, int height, double deadline_ms, int requested = 2) const;
  // Whole plan times (ns) by scale for a width x height frame (SessionOptions::initial_plan_ns).
  std::map<int, double> plan_ns(int width, int height) const;
  // Blends one frame's measured costs in, planned at `scale` (`weight` of it).
  void learn(int scale, double plan_ns_per_pixel, double post_ns_per_pixel, double weight);
};

// What one session asks of the machine.
struct SessionDemand {
  int width = 1024, height = 768;
  double fps = 30.0;
  double deadline_ms = 33.3;
  // The least a frame may trace and still be worth sending, as a share of its pixels; 0:
  // the base lattice of the scene's views (CostModel::base_ray_fraction), with which every
  // frame reconstructs.
  double min_ray_fraction = 0.0;
  double fixed_ns_per_pixel = 0;   // this session's scene's at its plan scale, where measured (0: the model's)
  double coarsest_fixed_ns_per_pixel = 0;  // the same at the coarsest plan (0: the model's)
  double coarse_ns_per_ray = 0;  // its base lattice in the coarse look (0: the model's)
  // Every frame traces every pixel (SamplingMode::Full): no plan, no lattice, no deadline cut.
  bool full_frames = false;
  // A traced pixel of this session's look against one of the look ns_per_ray was measured
  // in (its rays per pixel: 9 for 16 AO samples against primary + shadow).
  double pixel_cost = 1.0;
};

// Per-frame cost of a session as the machine measures it: fixed per-pixel work (lines,
// feature buffer, queue, reconstruction, display, encoding) plus the minimum rays.
// Two fixed costs: a new view planned at the feature-buffer scale its deadline affords, what
// a session costs while it has time (admission shares the machine by it), and planned at
// the coarsest scale a session falls back to when planning eats its deadline
// (kCoarsestPlanScale) from coverage alone, what its frames cost at the minimum quality
// (admission checks that this fits the deadline).
struct CostModel {
  double fixed_ns_per_pixel = 20.0;  // where `fixed` is empty (nothing measured yet)
  FixedCosts fixed;                  // measured by plan scale: what frame_ns() reckons with
  double coarsest_fixed_ns_per_pixel = 0.0;  // 0: as fixed_ns_per_pixel
  double ns_per_ray = 150.0;       // a SciVis pixel (primary + shadow + AO) on all cores
  double base_ray_fraction = 1.0 / 64.0;  // the base lattice's rays per pixel (less where background)
  // A base-lattice pixel in the coarse look (primary + Lambert + shadow), which a frame short
  // of time traces it with (FrameSession); 0: as ns_per_ray.
  double coarse_ns_per_ray = 0.0;
  // Share of the machine admission may hand out to sessions sharing it, reckoned from their
  // median fixed costs: the rest absorbs the tracing every frame needs, the slow frames
  // (1.5x the median at the 99.9th percentile here), network threads, the OS, and frames of
  // sessions whose phases collide. At 0.85, four 320x240 viewers on 2 cores missed 1.3% of
  // their deadlines; at 0.75, three 640x480 bunny viewers (21% each) missed 17%. Those shares
  // came from a plan at 1/2, three times what the viewers' 1/8 plans cost; reckoned at the
  // plan scale a deadline affords, 0.6 admitted two such viewers (20.6% each, the load client
  // on the same 2 cores), which left 0.11-0.17% of frames over deadline + 1 ms in 3 of 4 runs.
  double utilization = 0.4;

  double frame_ns(const SessionDemand& d) const;  // at the plan scale its deadline affords
  // The least a frame can be: planned at the coarsest scale from coverage alone (what a
  // session short of time falls back to), its base lattice in the coarse look.
  double least_frame_ns(const SessionDemand& d) const;
  double min_rays(const SessionDemand& d) const;        // per pixel
  // A frame that traces every pixel (SessionDemand::full_frames): the post-trace stages and
  // each pixel's rays.
  double full_frame_ns(const SessionDemand& d) const;
};

// The cost model measured on this machine: new views of `scene` at width x height through
// a FrameScheduler as served frames are (its crew traces): in `mode` at each plan scale
// from the default down to the coarsest, and as the least frame (at the coarsest scale, in the pattern's order, in the
// coarse look); the least of three after two warm-up views each, a ray cap keeping every
// probe frame short.
CostModel measure_cost_model(std::shared_ptr<const Scene> scene, std::shared_ptr<const FeatureCache> cache,
                             const ShadingSettings& shading, int width, int height, SamplingMode mode);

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

// Runs jobs one at a time on a worker thread, earliest due first. The running frame's trace
// yields (stops claiming rays) when the waiting frames must start to keep their deadlines,
// so frames of several sessions share the cores instead of the first taking all. "Must
// start" is the queue's latest start: waiting frames run one after another, so a frame due
// later pushes the start of every one due before it back by its own need (EDF's demand).
class FrameScheduler {
 public:
  explicit FrameScheduler(Clock clock = steady_clock_source());
  ~FrameScheduler();
  FrameScheduler(const FrameScheduler&) = delete;
  FrameScheduler& operator=(const FrameScheduler&) = delete;

  // Queues `job` to run when it is the earliest due; the future carries its exception.
  // `need_ns`: what it must have before `due_ns` (its plan and post-trace reserve); `post_ns`:
  // how long it runs after a yield (the running job's share of a waiting one's start time);
  // `want_ns`: the tracing it should get on top of its need while the queue leaves room.
  std::future<void> submit(int64_t due_ns, std::function<void()> job, int64_t need_ns = 0, int64_t post_ns = 0,
                           int64_t want_ns = 0);
  // A frame of `session` (which the caller keeps alive until the future is ready).
  std::future<RenderedFrame> submit_frame(FrameSession& session, const FrameRequest& request);
  // A full-quality frame (SamplingMode::Full), each part of it a job due at its deadline, so
  // frames due sooner run between the parts; blocks until it is done.
  RenderedFrame render_full_frame(FrameSession& session, const FrameRequest& request);
  // From inside the running job: runs the queued jobs due before `due_ns` here, one after
  // another, the running one counted as waiting with `need_ns` left to do (so theirs yield in
  // time for it). Returns whether it ran any.
  bool run_sooner(int64_t due_ns, int64_t need_ns);
  size_t pending() const;
  // When the running frame's trace must stop for the most urgent waiting one (INT64_MAX: none).
  int64_t yield_ns() const { return yield_ns_.load(std::memory_order_relaxed); }
  // The share of a waiting frame's deadline kept for its own tracing when it makes the
  // running frame yield.
  static constexpr double kWaitingTraceShare = 0.2;
  void stop();  // finishes the running job, fails the queued ones

 private:
  struct Job {
    int64_t due_ns;
    uint64_t seq;  // FIFO among equal due times
    std::function<void()> run;
    std::shared_ptr<std::promise<void>> done;
    int64_t need_ns = 0, want_ns = 0;
    int64_t post_ns = 0;
    bool operator>(const Job& o) const { return due_ns != o.due_ns ? due_ns > o.due_ns : seq > o.seq; }
  };
  void loop();
  // With mutex_ held: takes the earliest job off the queue and its needs off waiting_.
  Job pop_locked();
  static void run_job(Job& job);
  void update_yield_locked();

  Clock clock_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::priority_queue<Job, std::vector<Job>, std::greater<Job>> jobs_;
  uint64_t seq_ = 0;
  struct Need {
    int64_t need_ns, want_ns;
  };
  std::multimap<int64_t, Need> waiting_;  // the queued jobs' needs, by due time
  int64_t running_post_ns_ = 0;         // of the job running, if any
  bool running_ = false;
  std::atomic<int64_t> yield_ns_{INT64_MAX};
  bool stopping_ = false;
  TraceCrew crew_;  // the frames' trace helpers (stall-tolerant tracing); before worker_
  std::thread worker_;
};

}  // namespace hardline
