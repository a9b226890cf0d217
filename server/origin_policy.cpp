#include "origin_policy.h"

#include <algorithm>
#include <cctype>

#include <boost/asio/ip/address.hpp>

namespace hardline {

namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return out;
}

// "name", "name:port", "[v6]" or "[v6]:port" -> the name (brackets kept off) and the port
// text (empty when absent). False for anything else.
bool split_authority(std::string_view a, std::string& name, std::string& port) {
  if (a.empty()) return false;
  if (a.front() == '[') {
    const size_t close = a.find(']');
    if (close == std::string_view::npos) return false;
    name = std::string(a.substr(1, close - 1));
    const std::string_view rest = a.substr(close + 1);
    if (!rest.empty() && rest.front() != ':') return false;
    port = rest.empty() ? "" : std::string(rest.substr(1));
  } else {
    const size_t colon = a.rfind(':');
    name = std::string(a.substr(0, colon));
    port = colon == std::string_view::npos ? "" : std::string(a.substr(colon + 1));
    if (name.find(':') != std::string::npos) return false;  // an unbracketed v6 address
  }
  if (name.empty() || !std::all_of(port.begin(), port.end(), [](unsigned char c) { return std::isdigit(c); }))
    return false;
  return port.size() <= 5;
}

bool is_ip_literal(const std::string& name) {
  boost::system::error_code ec;
  boost::asio::ip::make_address(name, ec);
  return !ec;
}

}  // namespace

bool OriginPolicy::host_allowed(std::string_view host) const {
  std::string name, port;
  if (!split_authority(host, name, port)) return false;
  name = lower(name);
  if (is_ip_literal(name)) return true;
  if (name == "localhost") return true;  // a name no attacker can point elsewhere
  const std::string with_port = port.empty() ? name : name + ":" + port;
  return std::find(public_hosts.begin(), public_hosts.end(), name) != public_hosts.end() ||
         std::find(public_hosts.begin(), public_hosts.end(), with_port) != public_hosts.end();
}

bool OriginPolicy::origin_allowed(std::string_view origin, std::string_view host) const {
  const std::string o = lower(origin);
  if (std::find(allow_origins.begin(), allow_origins.end(), o) != allow_origins.end()) return true;
  for (const std::string_view scheme : {"http://", "https://"}) {
    if (o.rfind(scheme, 0) != 0) continue;
    const std::string authority = o.substr(scheme.size());
    return !authority.empty() && authority == lower(host) && host_allowed(authority);
  }
  return false;  // "null", other schemes, garbage
}

}  // namespace hardline
