#pragma once
// Which Host a request may name and which Origin a browser may send it from (PROTOCOL.md
// "Security"). Without these checks any web page a user visits could open a WebSocket to a
// server on their loopback or post an upload to it, and DNS rebinding (a name the attacker
// controls, pointed at 127.0.0.1) would reach the rest.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace hardline {

struct OriginPolicy {
  uint16_t port = 0;                      // the bound port
  bool loopback = true;                   // bound to a loopback address
  std::vector<std::string> public_hosts;  // names the server is reached by (--public-host), lower case
  std::vector<std::string> allow_origins; // other origins allowed (--allow-origin), "scheme://host[:port]"

  // A Host header names an IP address (a name is what rebinding needs), "localhost", or one
  // of public_hosts (with or without a port).
  bool host_allowed(std::string_view host) const;
  // A browser's Origin: the server's own (its scheme and authority as the Host names it) or
  // one of allow_origins. "null" (sandboxed frames, file pages) never.
  bool origin_allowed(std::string_view origin, std::string_view host) const;
};

}  // namespace hardline
