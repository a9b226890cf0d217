#pragma once
// The network side of `hardline serve`: HTTP and WebSocket on one port (Boost.Beast, all of
// it in http_server.cpp). Endpoints: PROTOCOL.md "HTTP endpoints".
#include <cstdint>
#include <string>

#include "session.h"

namespace hardline {

struct ServerOptions {
  std::string host = "127.0.0.1";
  uint16_t port = 8080;          // 0: an ephemeral port (printed)
  int io_threads = 2;
  int job_threads = 2;           // uploads, off the network threads
  // Stills wait on the frame scheduler, which orders them with the sessions' frames by
  // deadline; a thread each lets that many be queued there at once.
  int still_threads = 8;
  size_t max_connections = 256;
  size_t max_pending_jobs = 32;  // uploads queued beyond this get 429 overloaded
  size_t max_pending_stills = 16;  // stills waiting for a thread beyond this get 429 overloaded
  size_t max_upload_bytes = size_t(256) << 20;
  double shutdown_grace_s = 5.0; // SIGTERM: how long frames in flight and closes may take
  double hello_timeout_s = 10.0; // a WebSocket without a valid hello by then is closed
  bool quiet = false;
  // Names the server is reached by beyond IP addresses (a reverse proxy's), and other
  // origins whose pages may use it (OriginPolicy).
  std::vector<std::string> public_hosts;
  std::vector<std::string> allow_origins;
  // Reverse proxies (IP addresses) whose connections ClientLimits does not count and whose
  // X-Forwarded-For (its last entry) names the client wrong tokens count against.
  std::vector<std::string> trusted_proxies;
};

// Listens, prints "listening on HOST:PORT" on stdout, serves until SIGTERM or SIGINT, then
// finishes the frames in flight, closes sessions with 1001 and returns 0. Throws
// std::runtime_error when it cannot listen.
int run_http_server(const ServerOptions& options, ServiceContext& ctx);

}  // namespace hardline
