#pragma once
// Helper threads for stall-tolerant tracing (schedule/deadline_trace.h). A frame's trace
// runs on these helpers while the frame's thread keeps time; unlike a TBB parallel_for, the
// frame never joins them, so a helper the OS descheduled in the middle of a chunk cannot
// hold the frame past its deadline: the frame drops that chunk and goes on.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace hardline {

class TraceCrew {
 public:
  using Work = std::function<void(int slot)>;

  explicit TraceCrew(int helpers);
  ~TraceCrew();  // joins the helpers, each after its current work
  TraceCrew(const TraceCrew&) = delete;
  TraceCrew& operator=(const TraceCrew&) = delete;

  int helpers() const { return int(threads_.size()); }
  static constexpr int kHelperNice = 5;  // Linux weight 335 against 1024 at nice 0
  // Makes `work` current: every helper that is free, or becomes free while it is current,
  // calls it once with its slot (1..helpers). Returns at once.
  void start(std::shared_ptr<const Work> work);
  // The current work takes no more helpers (those inside it finish on their own).
  void finish();

 private:
  void loop(int slot);

  std::mutex mutex_;
  std::condition_variable wake_;
  std::shared_ptr<const Work> work_;
  uint64_t generation_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace hardline
