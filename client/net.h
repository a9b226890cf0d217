#pragma once
// The client side of the wire (PROTOCOL.md), for hardline-client and the server tests:
// blocking HTTP requests, a blocking WebSocket with read timeouts, and the load-test driver.
// All of Boost.Beast stays in net.cpp; this header is plain C++.
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "protocol/frame.h"
#include "protocol/messages.h"

namespace hardline::client {

// "http://HOST:PORT[/...]" or "ws://HOST:PORT[/...]"; throws std::invalid_argument.
struct Url {
  std::string host;
  std::string port;
  std::string local_address;  // the address to connect from (an IP; empty: the system's pick)
};
Url parse_url(const std::string& url);

struct HttpResult {
  int status = 0;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
};

// One request on a fresh connection. Throws std::runtime_error on network failure.
HttpResult http_request(const Url& url, const std::string& method, const std::string& target,
                        const std::string& body = "", const std::optional<std::string>& token = std::nullopt,
                        const std::string& content_type = "application/json",
                        std::chrono::milliseconds timeout = std::chrono::seconds(60));

// A blocking WebSocket client (one thread). read() waits at most `timeout`.
class WsClient {
 public:
  struct Message {
    enum class Kind { Text, Binary, Closed, Timeout, Error } kind = Kind::Error;
    std::string data;       // the message, or the error text
    int close_code = 0;     // for Closed
    std::string close_reason;
  };

  WsClient();
  ~WsClient();
  WsClient(const WsClient&) = delete;
  WsClient& operator=(const WsClient&) = delete;

  // Connects and upgrades at `target`. On a refused upgrade returns false, with the HTTP
  // status in *status (0 for a network failure) and the reason in *error.
  bool connect(const Url& url, const std::string& target, const std::optional<std::string>& bearer, int* status,
               std::string* error);
  bool send_text(const std::string& text);
  bool send_binary(const std::string& bytes);
  Message read(std::chrono::milliseconds timeout);
  void close(int code = 1000);
  // Drops the TCP connection without a close handshake (a client that vanishes).
  void abort();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The load-test harness: N sessions on one io_context, each an orbiting camera updated at
// the target rate, until `duration`.
struct LoadOptions {
  Url url;
  std::string scene;
  int sessions = 1;
  double fps = 30.0;
  double duration_s = 10.0;
  int width = 640;
  int height = 480;
  std::optional<double> deadline_ms;
  std::optional<std::string> token;
  protocol::RenderSettings settings;
  double orbit_period_s = 8.0;  // one turn around the scene
};

struct FrameRecord {
  double recv_s = 0.0;      // since the session's welcome
  double frame_ms = 0.0;    // server frame time (header)
  double deadline_ms = 0.0; // header
  double latency_ms = -1.0; // camera update sent -> frame showing it received (-1: unknown)
  uint32_t bytes = 0;
  float traced_share = 0.0f;
  uint8_t flags = 0;
};

struct SessionRecord {
  int index = 0;
  bool welcomed = false;
  bool refused = false;          // too_many_sessions
  std::string refusal;           // the server's reason, when refused
  std::vector<std::string> errors;  // error codes or network failures
  double active_s = 0.0;         // welcome to end
  double deadline_ms = 0.0;      // as the server announced it
  uint64_t camera_updates = 0;
  std::vector<FrameRecord> frames;
};

std::vector<SessionRecord> run_load(const LoadOptions& options);

}  // namespace hardline::client
