#include "schedule/frame_scheduler.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <tbb/global_control.h>

#include "common/threads.h"
#include "schedule/plan_scale_book.h"

namespace hardline {

std::map<int, double> FixedCosts::plan_ns(int width, int height) const {
  std::map<int, double> out;
  for (const auto& [scale, ns] : plan_ns_per_pixel) out[scale] = ns * double(width) * double(height);
  return out;
}

double FixedCosts::ns_per_pixel(int width, int height, double deadline_ms, int requested) const {
  if (plan_ns_per_pixel.empty()) return 0.0;
  const double pixels = double(width) * double(height);
  const PlanScaleBook book(plan_ns(width, height));  // as a session's reads once it planned at each scale
  // From the coarsest, view after view, to where the session settles (the rule goes finer
  // one measured scale a view, and only to one under its fine share).
  int scale = kCoarsestPlanScale;
  for (int view = 0; view < 8; ++view) {
    const int next = choose_plan_scale(book, scale, requested, deadline_ms * 1e6);
    if (next == scale) break;
    scale = next;
  }
  return book.estimate(scale) / pixels + post_ns_per_pixel;
}

void FixedCosts::learn(int scale, double plan, double post, double weight) {
  auto [it, fresh] = plan_ns_per_pixel.emplace(scale, plan);
  if (!fresh) it->second += weight * (plan - it->second);
  post_ns_per_pixel = post_ns_per_pixel > 0.0 ? post_ns_per_pixel + weight * (post - post_ns_per_pixel) : post;
}

double CostModel::min_rays(const SessionDemand& d) const {
  return d.min_ray_fraction > 0.0 ? d.min_ray_fraction : base_ray_fraction;
}

// A frame of `d` at `fixed_ns_per_pixel` of fixed work, with its minimum rays at `ns_per_ray`.
static double frame_ns_at(const CostModel& m, const SessionDemand& d, double fixed_ns_per_pixel, double ns_per_ray) {
  const double pixels = double(d.width) * double(d.height);
  return pixels * fixed_ns_per_pixel + pixels * m.min_rays(d) * ns_per_ray;
}

double CostModel::frame_ns(const SessionDemand& d) const {
  if (d.full_frames) return full_frame_ns(d);
  double fixed_ns = d.fixed_ns_per_pixel;
  if (!(fixed_ns > 0.0)) fixed_ns = fixed.ns_per_pixel(d.width, d.height, d.deadline_ms);
  if (!(fixed_ns > 0.0)) fixed_ns = fixed_ns_per_pixel;
  return frame_ns_at(*this, d, fixed_ns, ns_per_ray * std::max(1.0, d.pixel_cost));
}

double CostModel::full_frame_ns(const SessionDemand& d) const {
  const double pixels = double(d.width) * double(d.height);
  const double post = fixed.post_ns_per_pixel > 0.0 ? fixed.post_ns_per_pixel : fixed_ns_per_pixel;
  return pixels * post + pixels * ns_per_ray * std::max(1.0, d.pixel_cost);
}

double CostModel::least_frame_ns(const SessionDemand& d) const {
  if (d.full_frames) return full_frame_ns(d);
  const double coarsest = d.coarsest_fixed_ns_per_pixel > 0.0 ? d.coarsest_fixed_ns_per_pixel : coarsest_fixed_ns_per_pixel;
  if (!(coarsest > 0.0)) return frame_ns(d);
  const double coarse = d.coarse_ns_per_ray > 0.0 ? d.coarse_ns_per_ray : coarse_ns_per_ray;
  return frame_ns_at(*this, d, coarsest, coarse > 0.0 ? coarse : ns_per_ray);
}

CostModel measure_cost_model(std::shared_ptr<const Scene> scene, std::shared_ptr<const FeatureCache> cache,
                             const ShadingSettings& shading, int width, int height, SamplingMode mode) {
  FrameScheduler scheduler;
  const double pixels = double(width) * double(height);
  CostModel model;
  // Of three new views after two warm-ups (cold caches, allocations, first touches), the
  // least fixed cost per pixel, and that frame's cost per traced ray and base lattice: a busy
  // moment (a scene loading beside it) must not make the machine look slower than it is.
  struct Probe {
    double fixed_ns_per_pixel = std::numeric_limits<double>::infinity(), ns_per_ray = 0, base_ray_fraction = 0;
    double plan_ns_per_pixel = 0, post_ns_per_pixel = 0;  // the least frame's fixed cost, split
    bool traced = false;  // some least frame traced rays (else the two above say nothing)
  };
  auto fixed_at = [&](FrameSession& probe, int plan_scale, SamplingMode probe_mode) {
    probe.calibrate(width, height, ImageFormat::Jpeg);
    FrameRequest req;
    req.width = width;
    req.height = height;
    req.mode = probe_mode;
    req.settings.featurebuf.scale = plan_scale;  // the finest allowed: a 1 s deadline affords it
    req.deadline_ms = 1000.0;
    req.max_rays = std::max<size_t>(256, size_t(pixels / 50.0));  // 2 % of the pixels: time enough per ray
    Probe least;
    for (int i = 0; i < 5; ++i) {
      req.camera = orbit_camera(scene->bounds(), Orbit{5.0f * float(i), 20.0f, 2.5f});  // a new view, planned again
      req.arrival_ns = steady_now_ns();
      const FrameStats st = scheduler.submit_frame(probe, req).get().stats;
      if (i < 2) continue;
      const double plan = st.plan_ms * 1e6 / pixels;
      const double post = (st.reconstruct_ms + st.display_ms + st.encode_ms) * 1e6 / pixels;
      if (plan + post < least.fixed_ns_per_pixel) {
        least.fixed_ns_per_pixel = plan + post;
        least.plan_ns_per_pixel = plan;
        least.post_ns_per_pixel = post;
        if (st.rays_this_frame) {
          least.ns_per_ray = st.trace_ms * 1e6 / double(st.rays_this_frame);
          least.base_ray_fraction = double(st.base_rays) / pixels;
          least.traced = true;
        }
      }
    }
    return least;
  };
  const SamplingMode probe_mode = mode == SamplingMode::Subsample ? SamplingMode::Pattern : mode;
  FrameSession probe(scene, cache, shading);
  const int requested_scale = FeatureBufferOptions{}.scale;
  const Probe requested = fixed_at(probe, requested_scale, probe_mode);
  model.fixed_ns_per_pixel = requested.fixed_ns_per_pixel;
  model.ns_per_ray = requested.ns_per_ray;
  if (requested.traced) model.base_ray_fraction = requested.base_ray_fraction;
  // A session plans coarser when its deadline is short: each scale's own plan cost (a CT
  // volume's do not halve with the scale), the post-trace stages the least seen.
  model.fixed.plan_ns_per_pixel[requested_scale] = requested.plan_ns_per_pixel;
  model.fixed.post_ns_per_pixel = requested.post_ns_per_pixel;
  for (int scale = requested_scale * 2; scale <= kCoarsestPlanScale; scale *= 2) {
    const Probe coarser = fixed_at(probe, scale, probe_mode);
    model.fixed.plan_ns_per_pixel[scale] = coarser.plan_ns_per_pixel;
    model.fixed.post_ns_per_pixel = std::min(model.fixed.post_ns_per_pixel, coarser.post_ns_per_pixel);
  }
  FrameSession least(scene, cache, probe.coarse_shading());
  const Probe coarsest = fixed_at(least, kCoarsestPlanScale, SamplingMode::Pattern);
  model.coarsest_fixed_ns_per_pixel = coarsest.fixed_ns_per_pixel;
  model.coarse_ns_per_ray = coarsest.ns_per_ray;
  return model;
}

double AdmissionControl::load_locked() const {
  double load = 0.0;
  for (const auto& [id, d] : admitted_) load += d.fps * model_.frame_ns(d) / 1e9;
  return load;
}

double AdmissionControl::load() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return load_locked();
}

void AdmissionControl::set_model(const CostModel& model) {
  std::lock_guard<std::mutex> lock(mutex_);
  model_ = model;
}

CostModel AdmissionControl::model() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return model_;
}

AdmissionDecision AdmissionControl::admit(uint64_t session, const SessionDemand& d) {
  std::lock_guard<std::mutex> lock(mutex_);
  AdmissionDecision out;
  if (!(d.fps > 0.0) || !std::isfinite(d.fps) || !(d.deadline_ms > 0.0) || d.width < 1 || d.height < 1) {
    out.reason = "invalid request: fps, deadline and size must be positive";
    out.load = load_locked();
    return out;
  }
  const double need_ms = model_.least_frame_ns(d) / 1e6;
  const double share = d.fps * model_.frame_ns(d) / 1e9;
  // A session already admitted asks again for a new size or rate: the others' load is what
  // it must fit beside, and a refusal leaves its admitted demand as it was.
  const auto self = admitted_.find(session);
  const double mine = self == admitted_.end() ? 0.0 : self->second.fps * model_.frame_ns(self->second) / 1e9;
  const double before = load_locked() - mine;
  const bool others = admitted_.size() > (self == admitted_.end() ? 0u : 1u);
  std::ostringstream why;
  why.precision(3);
  if (need_ms > d.deadline_ms) {
    why << "a " << d.width << "x" << d.height << (d.full_frames ? " full-quality" : "") << " frame needs at least "
        << need_ms << " ms here, over the " << d.deadline_ms << " ms deadline; ask for a smaller frame or a longer deadline"
        << (d.full_frames ? ", or the adaptive mode" : "");
    out.reason = why.str();
  } else if (others && before + share > model_.utilization) {
    // The utilization cap keeps headroom between sessions; a lone session that fits its
    // deadline (checked above) has the machine to itself.
    why << "the machine is at capacity: admitted sessions use " << 100.0 * before << "% of it and this one needs "
        << 100.0 * share << "% (limit " << 100.0 * model_.utilization
        << "%); ask for a lower frame rate or size, or retry when a session ends";
    out.reason = why.str();
  } else {
    admitted_[session] = d;
    out.admitted = true;
  }
  out.load = load_locked();
  return out;
}

void AdmissionControl::release(uint64_t session) {
  std::lock_guard<std::mutex> lock(mutex_);
  admitted_.erase(session);
}

// One trace helper per core (the frame's thread only keeps time while they trace).
FrameScheduler::FrameScheduler(Clock clock)
    : clock_(std::move(clock)),
      crew_(std::max(1, int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)))),
      worker_([this] { loop(); }) {}

FrameScheduler::~FrameScheduler() { stop(); }

std::future<void> FrameScheduler::submit(int64_t due_ns, std::function<void()> job, int64_t need_ns,
                                         int64_t post_ns, int64_t want_ns) {
  auto done = std::make_shared<std::promise<void>>();
  std::future<void> f = done->get_future();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) throw std::runtime_error("frame scheduler is stopping: no new frames");
    jobs_.push(Job{due_ns, seq_++, std::move(job), done, need_ns, want_ns, post_ns});
    waiting_.emplace(due_ns, Need{need_ns, want_ns});
    update_yield_locked();
  }
  wake_.notify_one();
  return f;
}

std::future<RenderedFrame> FrameScheduler::submit_frame(FrameSession& session, const FrameRequest& request) {
  auto result = std::make_shared<std::promise<RenderedFrame>>();
  std::future<RenderedFrame> f = result->get_future();
  const int64_t due = request.arrival_ns + ms_to_ns(request.deadline_ms);
  const int64_t post = session.reserve_ns(request.encoding);
  const int64_t need = session.plan_estimate_ns() + post;
  const int64_t want = int64_t(kWaitingTraceShare * double(ms_to_ns(request.deadline_ms)));
  FrameRequest r = request;
  r.yield_ns = &yield_ns_;
  r.crew = &crew_;
  r.give_way = [this, due, &session, encoding = request.encoding] {
    return run_sooner(due, session.reserve_ns(encoding));
  };
  std::future<void> ran = submit(due, [&session, r, result] {
    try {
      result->set_value(session.render(r));
    } catch (...) {
      result->set_exception(std::current_exception());
    }
  }, need, post, want);
  (void)ran;
  return f;
}

RenderedFrame FrameScheduler::render_full_frame(FrameSession& session, const FrameRequest& request) {
  const int64_t due = request.arrival_ns + ms_to_ns(request.deadline_ms);
  return session.render_full_in_parts(request, [&](const std::function<void()>& part) { submit(due, part).get(); });
}

size_t FrameScheduler::pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return jobs_.size();
}

void FrameScheduler::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ && !worker_.joinable()) return;
    stopping_ = true;
  }
  wake_.notify_all();
  if (worker_.joinable()) worker_.join();
}

void FrameScheduler::loop() {
  name_this_thread("hl-frames");
  for (;;) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
      if (stopping_) {
        while (!jobs_.empty()) {
          jobs_.top().done->set_exception(
              std::make_exception_ptr(std::runtime_error("frame scheduler stopped before this frame ran")));
          jobs_.pop();
        }
        return;
      }
      job = pop_locked();
      running_ = true;
      running_post_ns_ = job.post_ns;
      update_yield_locked();
    }
    run_job(job);
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = false;
  }
}

FrameScheduler::Job FrameScheduler::pop_locked() {
  Job job = jobs_.top();
  jobs_.pop();
  for (auto [it, end] = waiting_.equal_range(job.due_ns); it != end; ++it)
    if (it->second.need_ns == job.need_ns && it->second.want_ns == job.want_ns) {
      waiting_.erase(it);
      break;
    }
  return job;
}

void FrameScheduler::run_job(Job& job) {
  try {
    job.run();
    job.done->set_value();
  } catch (...) {
    job.done->set_exception(std::current_exception());
  }
}

bool FrameScheduler::run_sooner(int64_t due_ns, int64_t need_ns) {
  bool ran = false;
  for (;;) {
    Job job;
    std::multimap<int64_t, Need>::iterator self;
    int64_t post_ns = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (jobs_.empty() || jobs_.top().due_ns >= due_ns) break;
      job = pop_locked();
      self = waiting_.emplace(due_ns, Need{need_ns, 0});
      post_ns = std::exchange(running_post_ns_, job.post_ns);
      update_yield_locked();
    }
    run_job(job);
    ran = true;
    std::lock_guard<std::mutex> lock(mutex_);
    waiting_.erase(self);
    running_post_ns_ = post_ns;
    update_yield_locked();
  }
  return ran;
}

void FrameScheduler::update_yield_locked() {
  if (waiting_.empty() || !running_) return yield_ns_.store(INT64_MAX, std::memory_order_relaxed);
  // Latest starts, from the last due back: each frame starts by its own due less its need,
  // and early enough for the ones after it. With their trace shares while those still fit;
  // else with their needs alone, and the running frame, due first, keeps the slack (with
  // every share counted, four stills in flight left each a frame that traced nothing).
  int64_t must = INT64_MAX, want = INT64_MAX;
  for (auto it = waiting_.rbegin(); it != waiting_.rend(); ++it) {
    must = std::min(must, it->first) - it->second.need_ns;
    want = std::min(want, it->first) - it->second.need_ns - it->second.want_ns;
  }
  const int64_t start = want >= clock_() ? want : must;
  yield_ns_.store(start - running_post_ns_, std::memory_order_relaxed);
}

}  // namespace hardline
