#pragma once
// A fixed pool of threads for the server's blocking work (stills waiting on the frame
// scheduler, uploads streaming to disk), so none of it runs on a network thread. A bounded
// queue: a job past `max_pending` is refused (the caller answers 429), never queued.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace hardline {

class JobPool {
 public:
  JobPool(int threads, size_t max_pending);
  ~JobPool();  // stop()
  JobPool(const JobPool&) = delete;
  JobPool& operator=(const JobPool&) = delete;

  // False when the queue is full or the pool stopping: the job will not run.
  bool submit(std::function<void()> job);
  size_t busy() const;  // queued + running
  // Takes no more jobs, runs those queued, joins the threads.
  void stop();

 private:
  void loop();
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;
  std::vector<std::thread> threads_;
  size_t max_pending_;
  size_t running_ = 0;
  bool stopping_ = false;
};

}  // namespace hardline
