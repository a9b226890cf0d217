#include "client_limits.h"

#include <cmath>

namespace hardline {

bool ClientLimits::connect(const std::string& address) {
  std::lock_guard lock(mutex_);
  Entry& e = entries_[address];
  if (options_.connections_per_address > 0 && e.connections >= options_.connections_per_address) return false;
  ++e.connections;
  return true;
}

void ClientLimits::disconnect(const std::string& address) {
  std::lock_guard lock(mutex_);
  auto it = entries_.find(address);
  if (it == entries_.end()) return;
  if (it->second.connections > 0) --it->second.connections;
  if (it->second.connections == 0 && it->second.failures == 0) entries_.erase(it);
}

std::optional<int> ClientLimits::lockout_s(const std::string& address, int64_t now_ns) {
  std::lock_guard lock(mutex_);
  auto it = entries_.find(address);
  if (it == entries_.end() || it->second.failures < options_.token_failures) return std::nullopt;
  const int64_t left = it->second.window_start_ns + options_.window_ns - now_ns;
  if (left <= 0) {
    it->second.failures = 0;
    return std::nullopt;
  }
  return std::max(1, int(std::ceil(double(left) / 1e9)));
}

void ClientLimits::token_failed(const std::string& address, int64_t now_ns) {
  std::lock_guard lock(mutex_);
  if (entries_.size() >= options_.max_tracked && !entries_.count(address)) forget_idle(now_ns);
  Entry& e = entries_[address];
  if (e.failures == 0 || now_ns - e.window_start_ns >= options_.window_ns) {
    e.failures = 0;
    e.window_start_ns = now_ns;
  }
  ++e.failures;
}

void ClientLimits::forget_idle(int64_t now_ns) {
  for (auto it = entries_.begin(); it != entries_.end();) {
    const bool expired = now_ns - it->second.window_start_ns >= options_.window_ns;
    if (it->second.connections == 0 && expired) it = entries_.erase(it);
    else ++it;
  }
  // Still full of live lockouts: the one whose window started first goes (a map that grows
  // with every address an attacker has would be the attack).
  while (entries_.size() >= options_.max_tracked) {
    auto oldest = entries_.end();
    for (auto it = entries_.begin(); it != entries_.end(); ++it)
      if (it->second.connections == 0 && (oldest == entries_.end() || it->second.window_start_ns < oldest->second.window_start_ns))
        oldest = it;
    if (oldest == entries_.end()) return;
    entries_.erase(oldest);
  }
}

size_t ClientLimits::tracked() const {
  std::lock_guard lock(mutex_);
  return entries_.size();
}

}  // namespace hardline
