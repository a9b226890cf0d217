#pragma once
// Per client address (PROTOCOL.md "Security"): the connections it may hold at once, and the
// wrong tokens it may send in a window, past which every request from it is refused until
// the window ends, so a token cannot be guessed and one peer cannot take every connection.
// Behind a reverse proxy every client has the proxy's address: limit connections there.
#include <cstddef>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace hardline {

class ClientLimits {
 public:
  struct Options {
    size_t connections_per_address = 64;  // 0: no limit
    size_t token_failures = 10;           // wrong tokens per window before the lockout
    int64_t window_ns = 60'000'000'000;
    size_t max_tracked = 65'536;          // addresses remembered; the oldest idle ones go first
  };
  ClientLimits() = default;
  explicit ClientLimits(Options options) : options_(options) {}
  void set_options(const Options& options) {
    std::lock_guard lock(mutex_);
    options_ = options;
  }

  // False when `address` already holds its connections.
  bool connect(const std::string& address);
  void disconnect(const std::string& address);
  // Whole seconds until `address` may present a token again (at least 1); nullopt: now.
  std::optional<int> lockout_s(const std::string& address, int64_t now_ns);
  void token_failed(const std::string& address, int64_t now_ns);

  size_t tracked() const;  // for tests: the map stays bounded

 private:
  struct Entry {
    size_t connections = 0;
    size_t failures = 0;
    int64_t window_start_ns = 0;
  };
  void forget_idle(int64_t now_ns);  // with mutex_ held

  Options options_;
  mutable std::mutex mutex_;
  std::map<std::string, Entry> entries_;
};

}  // namespace hardline
