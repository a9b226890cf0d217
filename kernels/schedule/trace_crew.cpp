#include "schedule/trace_crew.h"

#include <stdexcept>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "common/threads.h"

namespace hardline {

TraceCrew::TraceCrew(int helpers) {
  if (helpers < 0) throw std::invalid_argument("trace crew: helpers must be >= 0");
  for (int i = 0; i < helpers; ++i) threads_.emplace_back([this, i] { loop(i + 1); });
}

TraceCrew::~TraceCrew() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    work_.reset();
  }
  wake_.notify_all();
  for (std::thread& t : threads_) t.join();
}

void TraceCrew::start(std::shared_ptr<const Work> work) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    work_ = std::move(work);
    ++generation_;
  }
  wake_.notify_all();
}

void TraceCrew::finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  work_.reset();
}

void TraceCrew::loop(int slot) {
  // Helpers run a little below the frame's thread: it sleeps while they trace and must get a
  // core back at once when the budget is spent (with all cores tracing at the same priority,
  // Linux let it wait up to 4 ms). Raising one's own nice value needs no privilege.
  setpriority(PRIO_PROCESS, id_t(syscall(SYS_gettid)), kHelperNice);
  name_this_thread("hl-trace-" + std::to_string(slot));
  uint64_t seen = 0;
  for (;;) {
    std::shared_ptr<const Work> work;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || (work_ && generation_ != seen); });
      if (stopping_) return;
      seen = generation_;
      work = work_;
    }
    (*work)(slot);  // the work holds what it touches: it may outlive the frame that made it
  }
}

}  // namespace hardline
