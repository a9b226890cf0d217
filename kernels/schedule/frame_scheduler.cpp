#include "schedule/frame_scheduler.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace hardline {

double CostModel::frame_ns(const SessionDemand& d) const {
  const double pixels = double(d.width) * double(d.height);
  return pixels * fixed_ns_per_pixel + pixels * d.min_ray_fraction * ns_per_ray;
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
  const double need_ms = model_.frame_ns(d) / 1e6;
  const double share = d.fps * need_ms / 1000.0;
  const double before = load_locked();
  std::ostringstream why;
  why.precision(3);
  if (need_ms > d.deadline_ms) {
    why << "a " << d.width << "x" << d.height << " frame needs at least " << need_ms << " ms here, over the "
        << d.deadline_ms << " ms deadline; ask for a smaller frame or a longer deadline";
    out.reason = why.str();
  } else if (before + share > model_.utilization) {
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

FrameScheduler::FrameScheduler(Clock clock) : clock_(std::move(clock)), worker_([this] { loop(); }) {}

FrameScheduler::~FrameScheduler() { stop(); }

std::future<void> FrameScheduler::submit(int64_t due_ns, std::function<void()> job) {
  auto done = std::make_shared<std::promise<void>>();
  std::future<void> f = done->get_future();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) throw std::runtime_error("frame scheduler is stopping: no new frames");
    jobs_.push(Job{due_ns, seq_++, std::move(job), done});
  }
  wake_.notify_one();
  return f;
}

std::future<RenderedFrame> FrameScheduler::submit_frame(FrameSession& session, const FrameRequest& request) {
  auto result = std::make_shared<std::promise<RenderedFrame>>();
  std::future<RenderedFrame> f = result->get_future();
  const int64_t due = request.arrival_ns + ms_to_ns(request.deadline_ms);
  std::future<void> ran = submit(due, [&session, request, result] {
    try {
      result->set_value(session.render(request));
    } catch (...) {
      result->set_exception(std::current_exception());
    }
  });
  (void)ran;
  return f;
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
      job = jobs_.top();
      jobs_.pop();
    }
    try {
      job.run();
      job.done->set_value();
    } catch (...) {
      job.done->set_exception(std::current_exception());
    }
  }
}

}  // namespace hardline
