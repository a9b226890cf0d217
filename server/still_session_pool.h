#pragma once
// Idle warm sessions for stills, by look key (scene, look, size, deadline class): a still takes
// one, renders, and gives it back, so the next still of its look is planned and budgeted as
// the last one's next frame would be, with its buffers already touched (a session's first
// frame faults them in, and ran past its deadline: docs/results/2026-12-22-stills.md). At most
// `per_key` a key; past `max_pixels` in all, the idle sessions of the key used least recently
// make room (a session dropped on its way back left every later still of its look to a cold
// one, for good, while keys nobody asked for kept theirs). Thread-safe.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace hardline {

template <class Session>  // Session::pixels(): what it holds, in frame pixels
class StillSessionPool {
 public:
  StillSessionPool(size_t per_key, size_t max_pixels) : per_key_(per_key), max_pixels_(max_pixels) {}

  // An idle session of `key`, or null (the caller makes a new one).
  std::unique_ptr<Session> take(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    used_[key] = ++uses_;
    auto it = idle_.find(key);
    if (it == idle_.end() || it->second.empty()) return nullptr;
    std::unique_ptr<Session> s = std::move(it->second.back());
    it->second.pop_back();
    pixels_ -= s->pixels();
    return s;
  }

  // Keeps `s` for `key` when there is room (evicting other keys' least recent); false: dropped.
  bool give_back(const std::string& key, std::unique_ptr<Session> s) {
    std::vector<std::unique_ptr<Session>> evicted;  // destroyed after the lock: big buffers
    std::lock_guard<std::mutex> lock(mutex_);
    used_[key] = ++uses_;
    auto& idle = idle_[key];
    if (idle.size() >= per_key_) return false;
    while (pixels_ + s->pixels() > max_pixels_) {
      std::unique_ptr<Session> e = evict_least_recent(key);
      if (!e) return false;
      evicted.push_back(std::move(e));
    }
    pixels_ += s->pixels();
    idle.push_back(std::move(s));
    return true;
  }

  // Whether `sessions` more of `pixels` each fit without evicting anything.
  bool has_room_for(size_t sessions, size_t pixels) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return pixels_ + sessions * pixels <= max_pixels_;
  }
  size_t idle(const std::string& key) const {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = idle_.find(key);
    return it == idle_.end() ? 0 : it->second.size();
  }
  size_t per_key() const { return per_key_; }

 private:
  // With mutex_ held: one idle session of the key used least recently, not `keep`'s.
  std::unique_ptr<Session> evict_least_recent(const std::string& keep) {
    auto oldest = idle_.end();
    for (auto it = idle_.begin(); it != idle_.end(); ++it)
      if (it->first != keep && !it->second.empty() && (oldest == idle_.end() || used_[it->first] < used_[oldest->first]))
        oldest = it;
    if (oldest == idle_.end()) return nullptr;
    std::unique_ptr<Session> s = std::move(oldest->second.back());
    oldest->second.pop_back();
    pixels_ -= s->pixels();
    return s;
  }

  const size_t per_key_, max_pixels_;
  mutable std::mutex mutex_;
  std::map<std::string, std::vector<std::unique_ptr<Session>>> idle_;
  std::map<std::string, uint64_t> used_;  // when a still of the key last took or gave back
  uint64_t uses_ = 0;
  size_t pixels_ = 0;
};

}  // namespace hardline
