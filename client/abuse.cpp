#include "abuse.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <thread>
#include <vector>

#include "protocol/errors.h"

namespace hardline::client {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
using nlohmann::json;
using Kind = WsClient::Message::Kind;

// A plain TCP connection from `url.local_address`, for what the HTTP client would not send:
// a body that never comes, a trickle, a header alone.
class RawSocket {
 public:
  explicit RawSocket(const Url& url) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in from{};
    from.sin_family = AF_INET;
    if (!url.local_address.empty() && inet_pton(AF_INET, url.local_address.c_str(), &from.sin_addr) == 1)
      bind(fd_, reinterpret_cast<sockaddr*>(&from), sizeof from);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(uint16_t(std::stoi(url.port)));
    if (inet_pton(AF_INET, url.host == "localhost" ? "127.0.0.1" : url.host.c_str(), &to.sin_addr) != 1 ||
        connect(fd_, reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) {
      close(fd_);
      fd_ = -1;
    }
  }
  ~RawSocket() {
    if (fd_ >= 0) close(fd_);
  }
  bool ok() const { return fd_ >= 0; }
  bool send(const std::string& s) { return fd_ >= 0 && ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL) == ssize_t(s.size()); }
  // What arrives within `wait` ("" on a closed or silent socket); stops at the header's end.
  std::string read_head(std::chrono::milliseconds wait) {
    std::string got;
    const auto until = Clock::now() + wait;
    while (fd_ >= 0 && Clock::now() < until && got.find("\r\n\r\n") == std::string::npos) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 20) <= 0) continue;
      char buf[4096];
      const ssize_t n = read(fd_, buf, sizeof buf);
      if (n <= 0) break;
      got.append(buf, size_t(n));
    }
    return got;
  }
  // Whether the server closed the connection within `wait`.
  bool closed_within(std::chrono::milliseconds wait) {
    const auto until = Clock::now() + wait;
    while (Clock::now() < until) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 20) <= 0) continue;
      char buf[4096];
      if (read(fd_, buf, sizeof buf) <= 0) return true;
    }
    return false;
  }

 private:
  int fd_ = -1;
};

std::string status_of(const std::string& head) { return head.size() >= 12 ? head.substr(9, 3) : "no answer"; }

std::string host_header(const Url& url) { return "Host: " + url.host + ":" + url.port + "\r\n"; }

// A session's end as the attack sees it: "close CODE", "timeout", ...
std::string ending(WsClient& ws, std::chrono::milliseconds wait) {
  const auto until = Clock::now() + wait;
  while (Clock::now() < until) {
    const auto m = ws.read(std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()));
    if (m.kind == Kind::Closed) return "close " + std::to_string(m.close_code);
    if (m.kind == Kind::Error) return "error";
    if (m.kind == Kind::Timeout) return "timeout";
  }
  return "timeout";
}

// An attack inside a session upgraded with the token: `attack`'s answer, or the upgrade's
// HTTP status when it is refused.
template <typename Attack>
std::string in_session(const Url& url, const std::optional<std::string>& token, Attack attack) {
  WsClient ws;
  int status = 0;
  std::string error;
  if (!ws.connect(url, "/api/stream", token, &status, &error)) return std::to_string(status);
  return attack(ws);
}

std::string hello(int width, int height, const std::optional<std::string>& token) {
  json h{{"type", "hello"}, {"protocol", 1}, {"scene", "builtin:default"}, {"width", width}, {"height", height},
         {"fps", 10}, {"settings", {{"shading", "primary"}}}};
  if (token) h["token"] = *token;
  return h.dump();
}

std::string triangle_gltf(const std::string& uri) {
  return R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
         R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
         R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
         R"("bufferViews":[{"buffer":0,"byteLength":36}],"buffers":[{"uri":")" + uri + R"(","byteLength":36}]})";
}

// An upload that must fail to load: its listing's error, then it is deleted again.
std::string hostile_upload(const Url& url, const std::optional<std::string>& token, const std::string& name,
                           const std::string& format, const std::string& body) {
  const HttpResult up = http_request(url, "POST", "/api/scenes?name=" + name + "&format=" + format, body, token,
                                     "application/octet-stream", 30s);
  if (up.status != 202) return std::to_string(up.status);
  std::string outcome = "still loading";
  for (const auto until = Clock::now() + 20s; Clock::now() < until; std::this_thread::sleep_for(50ms)) {
    const json listing = json::parse(http_request(url, "GET", "/api/scenes", "", token).body);
    for (const json& e : listing["scenes"])
      if (e["name"] == name && e["state"] != "queued" && e["state"] != "loading" && e["state"] != "receiving") {
        const std::string error = e.value("error", "");
        outcome = e["state"] == "error" ? (error.find("/etc") != std::string::npos ? "error naming a server path"
                                                                                  : "error entry")
                                        : "loaded";
      }
    if (outcome != "still loading") break;
  }
  http_request(url, "DELETE", "/api/scenes/" + name, "", token);
  return outcome;
}

struct Attack {
  const char* name;
  std::set<std::string> expected;  // answers that mean the server held
  std::function<std::string(const Url&, const std::optional<std::string>&, int round)> run;
};

std::vector<Attack> attacks() {
  return {
      {"tokenless_upload_of_1gb", {"401", "413"},
       [](const Url& url, const auto&, int) {
         RawSocket s(url);
         s.send("POST /api/scenes?name=big&format=ply HTTP/1.1\r\n" + host_header(url) +
                "Content-Type: application/octet-stream\r\nContent-Length: 1073741824\r\nExpect: 100-continue\r\n\r\n");
         return status_of(s.read_head(5s));
       }},
      {"idle_websockets_without_hello", {"held", "401"},
       [](const Url& url, const auto&, int) {
         std::vector<std::unique_ptr<WsClient>> idle;
         for (int i = 0; i < 6; ++i) {
           idle.push_back(std::make_unique<WsClient>());
           int status = 0;
           std::string error;
           if (!idle.back()->connect(url, "/api/stream", std::nullopt, &status, &error)) return std::to_string(status);
         }
         std::this_thread::sleep_for(1s);
         for (auto& ws : idle) ws->abort();
         return std::string("held");
       }},
      {"cross_site_upgrade", {"403"},
       [](const Url& url, const auto& token, int) {
         RawSocket s(url);
         s.send("GET /api/stream HTTP/1.1\r\n" + host_header(url) +
                "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nOrigin: http://evil.example\r\n\r\n");
         return status_of(s.read_head(5s));
       }},
      {"rebinding_host", {"403"},
       [](const Url& url, const auto& token, int) {
         RawSocket s(url);
         s.send("GET /api/scenes HTTP/1.1\r\nHost: rebind.evil.example\r\nConnection: close\r\n\r\n");
         return status_of(s.read_head(5s));
       }},
      {"trickled_refused_body", {"closed"},
       [](const Url& url, const auto&, int) {
         RawSocket s(url);
         s.send("POST /api/scenes?name=t&format=ply HTTP/1.1\r\n" + host_header(url) +
                "Content-Type: application/octet-stream\r\nContent-Length: 1073741824\r\n\r\n");
         s.read_head(2s);
         for (int i = 0; i < 16; ++i) {  // a byte every 0.5 s: the drain must not wait for it
           if (!s.send("x")) return std::string("closed");
           if (s.closed_within(500ms)) return std::string("closed");
         }
         return std::string("kept open");
       }},
      {"malformed_json_in_a_session", {"close 4001"},
       [](const Url& url, const auto& token, int) {
         return in_session(url, token, [](WsClient& ws) {
           ws.send_text(hello(32, 24, std::nullopt));
           ws.read(10s);
           ws.send_text("{\"type\":\"camera\",");
           return ending(ws, 10s);
         });
       }},
      {"deep_nesting_in_a_session", {"close 4001"},
       [](const Url& url, const auto& token, int) {
         return in_session(url, token, [](WsClient& ws) {
           ws.send_text(std::string(20000, '[') + std::string(20000, ']'));
           return ending(ws, 10s);
         });
       }},
      {"binary_message_in_a_session", {"close 4005"},
       [](const Url& url, const auto& token, int) {
         return in_session(url, token, [](WsClient& ws) {
           ws.send_binary(std::string(1000, '\0'));
           return ending(ws, 10s);
         });
       }},
      {"viewport_bomb", {"refused, not fatal"},
       [](const Url& url, const auto& token, int) {
         return in_session(url, token, [](WsClient& ws) {
           ws.send_text(hello(32, 24, std::nullopt));
           if (ws.read(10s).kind != Kind::Text) return std::string("no welcome");
           ws.send_text(R"({"type":"viewport","width":4096,"height":4096})");
           for (const auto until = Clock::now() + 10s; Clock::now() < until;) {
             const auto m = ws.read(2s);
             if (m.kind == Kind::Text && m.data.find("\"error\"") != std::string::npos)
               return std::string(m.data.find("\"fatal\":false") != std::string::npos ? "refused, not fatal" : "fatal");
             if (m.kind != Kind::Text && m.kind != Kind::Binary) break;
           }
           return std::string("taken");
         });
       }},
      {"disconnect_mid_frame", {"gone"},
       [](const Url& url, const auto& token, int) {
         return in_session(url, token, [](WsClient& ws) {
           ws.send_text(hello(640, 480, std::nullopt));
           ws.read(10s);
           ws.abort();
           return std::string("gone");
         });
       }},
      {"gltf_reading_etc_hostname", {"error entry"},
       [](const Url& url, const auto& token, int round) {
         return hostile_upload(url, token, "escape" + std::to_string(round), "gltf",
                               triangle_gltf("../../../../../../etc/hostname"));
       }},
      {"ply_of_2e64_empty_records", {"error entry"},
       [](const Url& url, const auto& token, int round) {
         return hostile_upload(url, token, "spin" + std::to_string(round), "ply",
                               "ply\nformat ascii 1.0\nelement junk 18446744073709551615\nelement vertex 3\n"
                               "property float x\nproperty float y\nproperty float z\nend_header\n");
       }},
      // Last: it locks this round's address out, which would refuse the attacks after it.
      {"wrong_tokens_until_locked_out", {"429"},
       [](const Url& url, const auto&, int) {
         std::string last;
         for (int i = 0; i < 12; ++i)
           last = std::to_string(http_request(url, "GET", "/api/scenes", "", std::string(32, 'x')).status);
         return last;
       }},
  };
}

}  // namespace

json run_abuse(const AbuseOptions& options) {
  const std::vector<Attack> list = attacks();
  std::map<std::string, std::map<std::string, int>> answers;
  json unexpected = json::array();
  const bool loopback = options.url.host == "127.0.0.1" || options.url.host == "localhost";
  const auto until = Clock::now() + std::chrono::milliseconds(int64_t(options.duration_s * 1000));
  int round = 0;
  // Addresses start at a random place: a run right after another must not meet its lockouts.
  const unsigned first = std::random_device{}() % 62500;
  while (Clock::now() < until) {
    ++round;
    Url url = options.url;
    // 127.R.R.R: one address a round (the server's lockouts are per address).
    const unsigned n = (first + unsigned(round)) % 62500;
    if (loopback) url.local_address = "127.2." + std::to_string(n / 250) + "." + std::to_string(n % 250 + 1);
    for (const Attack& a : list) {  // a round started is finished: every attack runs as often
      std::string answer;
      try {
        answer = a.run(url, options.token, round);
      } catch (const std::exception& e) {
        answer = std::string("failed: ") + e.what();
      }
      ++answers[a.name][answer];
      if (!a.expected.count(answer) && unexpected.size() < 100)
        unexpected.push_back({{"round", round}, {"attack", a.name}, {"answer", answer}});
    }
  }
  json per_attack = json::object();
  for (const auto& [name, seen] : answers) per_attack[name] = seen;
  return {{"rounds", round}, {"duration_s", options.duration_s}, {"attacks", per_attack}, {"unexpected", unexpected}};
}

}  // namespace hardline::client
