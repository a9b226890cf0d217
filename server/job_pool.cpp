#include "job_pool.h"

#include <cstdio>
#include <exception>

#include "service_error.h"

namespace hardline {

JobPool::JobPool(int threads, size_t max_pending) : max_pending_(max_pending) {
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { loop(); });
}

JobPool::~JobPool() { stop(); }

bool JobPool::submit(std::function<void()> job) {
  std::lock_guard lock(mutex_);
  if (stopping_ || jobs_.size() >= max_pending_) return false;
  jobs_.push_back(std::move(job));
  cv_.notify_one();
  return true;
}

size_t JobPool::busy() const {
  std::lock_guard lock(mutex_);
  return jobs_.size() + running_;
}

void JobPool::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
}

void JobPool::loop() {
  for (;;) {
    std::function<void()> job;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;
      job = std::move(jobs_.front());
      jobs_.pop_front();
      ++running_;
    }
    try {
      job();
    } catch (...) {  // the server's jobs answer every error themselves: this is a bug, said once
      std::fprintf(stderr, "http: a pooled job threw: %s\n", service_error_of(std::current_exception()).message.c_str());
    }
    std::lock_guard lock(mutex_);
    --running_;
  }
}

}  // namespace hardline
