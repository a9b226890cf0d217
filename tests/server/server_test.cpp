// Integration tests of `hardline serve` (PROTOCOL.md): the real binary on an ephemeral
// loopback port, driven over HTTP and WebSocket by the client library. No timings are
// asserted; rates are checked as "frames arrive" and "never more than the pacing allows".
#include <algorithm>
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "abuse.h"
#include "net.h"
#include "protocol/errors.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

namespace hc = hardline::client;
namespace hp = hardline::protocol;
namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
using Kind = hc::WsClient::Message::Kind;

namespace {

// `hardline serve` in a child process; stopped with SIGTERM (then SIGKILL) at the end.
class Server {
 public:
  explicit Server(std::vector<std::string> extra, const std::string& listen = "127.0.0.1:0") {
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], 1);
      const int devnull = open("/dev/null", O_WRONLY);
      if (!getenv("HARDLINE_TEST_SERVER_LOG")) dup2(devnull, 2);
      close(out[0]);
      std::vector<std::string> args{HARDLINE_CLI, "serve", "--listen", listen, "--threads", "2"};
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(out[1]);
    out_ = out[0];
    // "listening on HOST:PORT"
    std::string line;
    const auto until = Clock::now() + 30s;
    while (line.find('\n') == std::string::npos && Clock::now() < until) {
      pollfd p{out_, POLLIN, 0};
      if (poll(&p, 1, 100) <= 0) {
        int status;
        if (waitpid(pid_, &status, WNOHANG) == pid_) {
          exited_ = true;
          exit_status_ = status;
          return;
        }
        continue;
      }
      char buf[256];
      const ssize_t n = read(out_, buf, sizeof buf);
      if (n <= 0) break;
      line.append(buf, size_t(n));
    }
    const auto colon = line.rfind(':');
    if (line.rfind("listening on ", 0) == 0 && colon != std::string::npos)
      port_ = std::stoi(line.substr(colon + 1));
  }
  ~Server() {
    if (!exited_) {
      kill(pid_, SIGTERM);
      if (wait_exit(20s) < 0) {
        kill(pid_, SIGKILL);
        waitpid(pid_, nullptr, 0);
      }
    }
    close(out_);
  }
  int port() const { return port_; }
  hc::Url url() const { return {"127.0.0.1", std::to_string(port_)}; }
  pid_t pid() const { return pid_; }
  bool alive() {
    if (exited_) return false;
    int status;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exited_ = true;
      exit_status_ = status;
    }
    return !exited_;
  }
  // Waits for the process; returns its exit code, or -1 if it is still running.
  int wait_exit(std::chrono::milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    while (!exited_ && Clock::now() < until) {
      int status;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        exit_status_ = status;
        break;
      }
      std::this_thread::sleep_for(20ms);
    }
    if (!exited_) return -1;
    return WIFEXITED(exit_status_) ? WEXITSTATUS(exit_status_) : 128 + WTERMSIG(exit_status_);
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  int port_ = 0;
  bool exited_ = false;
  int exit_status_ = 0;
};

void wait_ready(const Server& s, const std::string& scene, const std::optional<std::string>& token = std::nullopt) {
  const auto until = Clock::now() + 60s;
  while (Clock::now() < until) {
    const auto r = hc::http_request(s.url(), "GET", "/api/scenes", "", token);
    ASSERT_EQ(r.status, 200) << r.body;
    const json listing = json::parse(r.body);
    for (const json& e : listing["scenes"])
      if (e["name"] == scene && (e["state"] == "ready" || e["state"] == "error")) return;
    std::this_thread::sleep_for(50ms);
  }
  FAIL() << scene << " not loaded in time";
}

json scene_entry(const Server& s, const std::string& scene) {
  const auto r = hc::http_request(s.url(), "GET", "/api/scenes");
  const json listing = json::parse(r.body);
  for (const json& e : listing["scenes"])
    if (e["name"] == scene) return e;
  return {};
}

std::string hello(const std::string& scene, int w = 64, int h = 48, double fps = 10, std::string extra = "") {
  return R"({"type":"hello","protocol":1,"scene":")" + scene + R"(","width":)" + std::to_string(w) +
         R"(,"height":)" + std::to_string(h) + R"(,"fps":)" + std::to_string(fps) + extra + "}";
}
std::string camera(uint64_t seq, double azimuth) {
  return R"({"type":"camera","seq":)" + std::to_string(seq) + R"(,"camera":{"orbit":{"azimuth":)" +
         std::to_string(azimuth) + R"(,"elevation":20,"distance":2.5}}})";
}

// Reads until a text message (skipping frames); returns its parse.
std::optional<hp::ServerMessage> next_text(hc::WsClient& ws, std::chrono::milliseconds timeout = 20s,
                                           hc::WsClient::Message* last = nullptr) {
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    auto m = ws.read(std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()));
    if (last) *last = m;
    if (m.kind == Kind::Text) return hp::parse_server_message(m.data);
    if (m.kind != Kind::Binary) return std::nullopt;
  }
  return std::nullopt;
}

std::optional<hp::FrameHeader> next_frame(hc::WsClient& ws, std::chrono::milliseconds timeout = 20s) {
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    auto m = ws.read(std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()));
    if (m.kind == Kind::Binary)
      return hp::decode_frame_header(reinterpret_cast<const uint8_t*>(m.data.data()), m.data.size());
    if (m.kind != Kind::Text) return std::nullopt;
  }
  return std::nullopt;
}

void open_session(hc::WsClient& ws, const Server& s, const std::string& hello_text,
                  const std::optional<std::string>& bearer = std::nullopt) {
  int status = 0;
  std::string error;
  ASSERT_TRUE(ws.connect(s.url(), "/api/stream", bearer, &status, &error)) << status << " " << error;
  ASSERT_TRUE(ws.send_text(hello_text));
}

// Opens a session with `hello_text` and waits for its welcome and its first frame.
void start_streaming(hc::WsClient& ws, const Server& s, const std::string& hello_text) {
  open_session(ws, s, hello_text);
  auto w = next_text(ws);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  ASSERT_TRUE(next_frame(ws));
}

// Expects the error message with `code`, then the close with its close code.
void expect_error_and_close(hc::WsClient& ws, hp::ErrorCode code) {
  hc::WsClient::Message last;
  auto m = next_text(ws, 20s, &last);
  ASSERT_TRUE(m) << "no error message (last read kind " << int(last.kind) << " " << last.data << ")";
  const auto* e = std::get_if<hp::ErrorMessage>(&*m);
  ASSERT_NE(e, nullptr) << hp::to_json(*m);
  EXPECT_EQ(e->code, code) << e->message;
  EXPECT_TRUE(e->fatal);
  hc::WsClient::Message c;
  for (int i = 0; i < 50; ++i) {
    c = ws.read(10s);
    if (c.kind != Kind::Binary && c.kind != Kind::Text) break;
  }
  ASSERT_EQ(c.kind, Kind::Closed) << c.data;
  EXPECT_EQ(c.close_code, hp::close_code(code));
}

fs::path temp_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("hardline-test-" + name + "-" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

const std::string kTriangleObj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n";

}  // namespace

TEST(Server, HealthScenesMetricsAndABrokenFileThatStaysAnErrorEntry) {
  const fs::path dir = temp_dir("scenes");
  std::ofstream(dir / "tetra.obj") << kTriangleObj;
  std::ofstream(dir / "broken.ply") << "ply\nformat nonsense\n";
  std::ofstream(dir / "notes.txt") << "not a scene";
  Server s({"--scenes", dir.string(), "--no-feature-cache"});
  ASSERT_GT(s.port(), 0);
  const auto h = hc::http_request(s.url(), "GET", "/healthz");
  EXPECT_EQ(h.status, 200);
  EXPECT_EQ(json::parse(h.body)["status"], "ok");
  wait_ready(s, "tetra");
  wait_ready(s, "broken");
  wait_ready(s, "builtin:default");
  EXPECT_EQ(scene_entry(s, "tetra")["state"], "ready");
  EXPECT_EQ(scene_entry(s, "tetra")["triangles"], 4);
  EXPECT_EQ(scene_entry(s, "broken")["state"], "error");
  EXPECT_NE(scene_entry(s, "broken")["error"].get<std::string>().find("broken.ply"), std::string::npos);
  EXPECT_TRUE(scene_entry(s, "notes").is_null());
  const auto m = hc::http_request(s.url(), "GET", "/metrics");
  EXPECT_EQ(m.status, 200);
  EXPECT_NE(m.body.find("hardline_frames_total{kind=\"stream\"} 0"), std::string::npos);
  EXPECT_NE(m.body.find("hardline_frame_seconds_bucket"), std::string::npos);
  EXPECT_NE(m.body.find("hardline_scenes{state=\"error\"} 1"), std::string::npos);
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/nothing").status, 404);
  EXPECT_EQ(hc::http_request(s.url(), "DELETE", "/api/render").status, 405);
  // A broken scene is refused by name, not by a crash.
  const auto r = hc::http_request(s.url(), "POST", "/api/render", R"({"scene":"broken","width":8,"height":8})");
  EXPECT_EQ(r.status, 409);
  EXPECT_TRUE(s.alive());
  fs::remove_all(dir);
}

TEST(Server, StillRenderOverHttpWithStatsHeaders) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  const auto r = hc::http_request(s.url(), "POST", "/api/render",
                                  R"({"scene":"builtin:default","width":48,"height":32,"format":"png",)"
                                  R"("settings":{"shading":"fast"}})");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.headers.at("content-type"), "image/png");
  ASSERT_GT(r.body.size(), 8u);
  EXPECT_EQ(r.body.substr(1, 3), "PNG");
  EXPECT_EQ(r.headers.at("x-hardline-width"), "48");
  EXPECT_EQ(std::stod(r.headers.at("x-hardline-traced-share")), 1.0);
  EXPECT_GT(std::stod(r.headers.at("x-hardline-rays")), 0.0);
  EXPECT_EQ(r.headers.at("x-hardline-mode"), "full");
  const auto d = hc::http_request(s.url(), "POST", "/api/render",
                                  R"({"scene":"builtin:default","width":64,"height":48,"format":"jpeg",)"
                                  R"("deadline_ms":200,"camera":{"orbit":{"azimuth":90,"elevation":10,"distance":3}}})");
  ASSERT_EQ(d.status, 200) << d.body;
  EXPECT_EQ(d.headers.at("content-type"), "image/jpeg");
  EXPECT_EQ(uint8_t(d.body[0]), 0xFF);
  EXPECT_EQ(uint8_t(d.body[1]), 0xD8);
  EXPECT_TRUE(d.headers.count("x-hardline-within-deadline"));
  EXPECT_LE(std::stod(d.headers.at("x-hardline-traced-share")), 1.0);
  // Bad requests get their code.
  auto code_of = [&](const std::string& body) {
    const auto e = hc::http_request(s.url(), "POST", "/api/render", body);
    try {
      return std::to_string(e.status) + " " + json::parse(e.body)["error"]["code"].get<std::string>();
    } catch (...) {
      return std::to_string(e.status) + " ?";
    }
  };
  EXPECT_EQ(code_of("{nope"), "400 malformed_json");
  EXPECT_EQ(code_of(R"({"scene":"nope"})"), "404 unknown_scene");
  EXPECT_EQ(code_of(R"({"scene":"../../etc/passwd"})"), "400 invalid_scene_name");
  EXPECT_EQ(code_of(R"({"scene":"builtin:default","width":5000,"height":10})"), "413 limit_exceeded");
  EXPECT_EQ(code_of(R"({"scene":"builtin:default","camera":{"eye":[0,0,0],"target":[0,0,0]}})"), "400 invalid_camera");
  EXPECT_EQ(code_of(std::string(70000, ' ')), "413 message_too_large");
  EXPECT_TRUE(s.alive());
}

// A still's deadline that not even the least frame meets is refused up front with the least
// that would do, and the scene goes on serving stills that can be met.
TEST(Server, AnUnmeetableStillDeadlineIsRefusedWithItsLeastWorkableFigure) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  const std::string still = R"({"scene":"builtin:default","width":320,"height":240,"format":"png",)"
                            R"("camera":{"orbit":{"azimuth":20,"elevation":15,"distance":2.5}},"deadline_ms":)";
  // The first still teaches the still session its costs (nothing is refused before that).
  ASSERT_EQ(hc::http_request(s.url(), "POST", "/api/render", still + "2000}").status, 200);
  const auto r = hc::http_request(s.url(), "POST", "/api/render", still + "1}");
  ASSERT_EQ(r.status, 422) << r.body;
  const json e = json::parse(r.body)["error"];
  EXPECT_EQ(e["code"], "deadline_too_short");
  EXPECT_GT(e["least_deadline_ms"].get<double>(), 1.0);
  EXPECT_NE(e["message"].get<std::string>().find("PNG"), std::string::npos) << "the figure is the encoding's";
  const auto ok = hc::http_request(s.url(), "POST", "/api/render", still + "2000}");
  EXPECT_EQ(ok.status, 200);
  EXPECT_EQ(ok.headers.at("x-hardline-within-deadline"), "true");
  EXPECT_TRUE(s.alive());
}

TEST(Server, StreamIsPacedAtTheSessionRateAndRefinesWhenTheCameraStops) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  hc::WsClient ws;
  // A fixed budget of 5% on the pattern: the deadline frames are partial, so refinement shows.
  open_session(ws, s, hello("builtin:default", 64, 48, 10,
                            R"(,"settings":{"shading":"fast","mode":"pattern","ray_fraction":0.05})"));
  auto w = next_text(ws);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  EXPECT_EQ(std::get<hp::Welcome>(*w).fps, 10.0);
  EXPECT_NEAR(std::get<hp::Welcome>(*w).deadline_ms, 100.0, 1e-9);
  // A moving camera for 2 s at 10 fps: frames arrive, never faster than the rate.
  const auto t0 = Clock::now();
  uint64_t frames = 0, last_id = 0, seq = 0, last_seq = 0;
  std::optional<hp::FrameHeader> last_frame;
  auto next_update = t0;
  while (Clock::now() - t0 < 2s) {
    if (Clock::now() >= next_update) {
      ++seq;
      ASSERT_TRUE(ws.send_text(camera(seq, 10.0 * double(seq))));
      next_update += 100ms;
    }
    auto m = ws.read(20ms);
    if (m.kind == Kind::Binary) {
      const auto h = hp::decode_frame_header(reinterpret_cast<const uint8_t*>(m.data.data()), m.data.size());
      EXPECT_GT(h.frame_id, last_id);
      EXPECT_GE(h.camera_seq, last_seq);
      EXPECT_EQ(h.width, 64u);
      EXPECT_EQ(h.payload_size + hp::kFrameHeaderSize, m.data.size());
      last_id = h.frame_id;
      last_seq = h.camera_seq;
      last_frame = h;
      ++frames;
    } else {
      ASSERT_TRUE(m.kind == Kind::Timeout || m.kind == Kind::Text) << m.data;
    }
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_GE(frames, 3u);
  EXPECT_LE(double(frames), elapsed * 10.0 + 3.0);  // paced: at most one frame start per period
  // The camera stops: refinement passes, more traced each time, until the full frame.
  std::vector<hp::FrameHeader> passes;
  if (last_frame && last_frame->camera_seq == seq) passes.push_back(*last_frame);
  while (passes.empty() || !(passes.back().flags & hp::kFlagConverged)) {
    auto h = next_frame(ws, 30s);
    ASSERT_TRUE(h) << "no converged frame";
    if (h->camera_seq == seq) passes.push_back(*h);
    ASSERT_LT(passes.size(), 64u);
  }
  ASSERT_GE(passes.size(), 2u);
  EXPECT_EQ(passes.back().traced_share, 1.0f);
  // The full render is not the end: a viewer's still camera goes on to its spp (16 by
  // default) samples per pixel, so a pass with every pixel traced comes before the converged one.
  EXPECT_TRUE(std::any_of(passes.begin(), passes.end(), [](const hp::FrameHeader& p) {
    return p.traced_share == 1.0f && !(p.flags & hp::kFlagConverged);
  }));
  for (size_t i = 1; i < passes.size(); ++i) {
    EXPECT_TRUE(passes[i].flags & hp::kFlagRefine);
    EXPECT_EQ(passes[i].pass, passes[i - 1].pass + 1);
    EXPECT_GE(passes[i].traced_share, passes[i - 1].traced_share);
  }
  // Converged: nothing more until something changes.
  auto quiet = ws.read(700ms);
  EXPECT_TRUE(quiet.kind == Kind::Timeout || quiet.kind == Kind::Text) << int(quiet.kind);
  ASSERT_TRUE(ws.send_text(R"({"type":"viewport","width":32,"height":16})"));
  auto h = next_frame(ws);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->width, 32u);
  EXPECT_EQ(h->height, 16u);
  EXPECT_EQ(h->pass, 0u);
  ws.close();
}

TEST(Server, AVolumeSceneTakesTransferFunctionsWithoutDroppingFrames) {
  const fs::path vdb = fs::path(HARDLINE_SHARED_DATA) / "volumes" / "ct_head_pitch.vdb";
  if (!fs::exists(vdb)) GTEST_SKIP() << "shared data absent: " << vdb;
  const fs::path dir = temp_dir("volume");
  fs::copy_file(vdb, dir / "ct_head.vdb");
  Server s({"--scenes", dir.string(), "--no-feature-cache"});
  wait_ready(s, "ct_head");
  hc::WsClient ws;
  open_session(ws, s, hello("ct_head", 64, 48, 10, R"(,"settings":{"transfer_function":"ct-bone"})"));
  auto w = next_text(ws);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  EXPECT_TRUE(std::get<hp::Welcome>(*w).volume);
  // A moving camera; half-way the transfer function becomes a custom one, whose lines are
  // built in the background: frames keep coming at the rate meanwhile.
  const auto t0 = Clock::now();
  uint64_t seq = 0, before = 0, after = 0;
  bool changed = false;
  auto next_update = t0;
  while (Clock::now() - t0 < 3s) {
    if (!changed && Clock::now() - t0 >= 1s) {
      ASSERT_TRUE(ws.send_text(
          R"({"type":"settings","volume_step":2,"transfer_function":{"name":"dense","points":[[0,0,0,0,0],[0.3,1,0.8,0.6,0.5],[1,1,1,1,1]]}})"));
      changed = true;
    }
    if (Clock::now() >= next_update) {
      ++seq;
      ASSERT_TRUE(ws.send_text(camera(seq, 10.0 * double(seq))));
      next_update += 100ms;
    }
    auto m = ws.read(20ms);
    if (m.kind == Kind::Binary) {
      (changed ? after : before) += 1;
    } else {
      ASSERT_TRUE(m.kind == Kind::Timeout || m.kind == Kind::Text) << m.data;
      if (m.kind == Kind::Text) {
        const auto msg = hp::parse_server_message(m.data);
        ASSERT_FALSE(std::holds_alternative<hp::ErrorMessage>(msg)) << m.data;
      }
    }
  }
  EXPECT_GE(before, 3u);
  EXPECT_GE(after, 8u) << "frames stopped while the new lines were built";
  // A transfer function the protocol refuses closes only this session, with its code.
  ASSERT_TRUE(ws.send_text(R"({"type":"settings","transfer_function":"ct-lungs"})"));
  expect_error_and_close(ws, hp::ErrorCode::InvalidField);
  EXPECT_TRUE(s.alive());
  fs::remove_all(dir);
}

TEST(Server, BadMessagesCloseOnlyTheirSessionWithTheirCode) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  hc::WsClient good;
  open_session(good, s, hello("builtin:default", 32, 24, 20, R"(,"settings":{"shading":"primary","mode":"full"})"));
  auto w = next_text(good);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  ASSERT_TRUE(next_frame(good));

  struct Case {
    const char* name;
    bool hello_first;
    std::string message;
    hp::ErrorCode code;
  };
  const std::string ok_hello = hello("builtin:default", 32, 24, 20, R"(,"settings":{"shading":"primary"})");
  std::string oversized = ok_hello;
  oversized.insert(oversized.size() - 1, std::string(64 * 1024, ' '));
  const std::vector<Case> cases{
      {"malformed json", false, "{\"type\": \"hello\", oops", hp::ErrorCode::MalformedJson},
      {"unknown type", false, R"({"type":"teleport"})", hp::ErrorCode::UnknownType},
      {"oversized", false, oversized, hp::ErrorCode::MessageTooLarge},
      {"nan camera (null)", true, R"({"type":"camera","seq":1,"camera":{"eye":[null,0,0],"target":[0,0,0]}})",
       hp::ErrorCode::InvalidCamera},
      {"nan camera (literal)", true, R"({"type":"camera","seq":1,"camera":{"eye":[NaN,0,0],"target":[0,0,0]}})",
       hp::ErrorCode::MalformedJson},
      {"degenerate camera", true, R"({"type":"camera","seq":1,"camera":{"eye":[1,1,1],"target":[1,1,1]}})",
       hp::ErrorCode::InvalidCamera},
      {"unknown scene", false, hello("nope"), hp::ErrorCode::UnknownScene},
      {"path traversal", false, hello("../../etc/passwd"), hp::ErrorCode::InvalidSceneName},
      {"camera before hello", false, camera(1, 0), hp::ErrorCode::UnexpectedMessage},
      {"second hello", true, ok_hello, hp::ErrorCode::UnexpectedMessage},
      {"too large a viewport", true, R"({"type":"viewport","width":4097,"height":4096})", hp::ErrorCode::LimitExceeded},
      {"wrong version", false, R"({"type":"hello","protocol":9,"scene":"builtin:default"})",
       hp::ErrorCode::UnsupportedVersion},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    hc::WsClient bad;
    if (c.hello_first) {
      open_session(bad, s, ok_hello);
      auto wb = next_text(bad);
      ASSERT_TRUE(wb && std::holds_alternative<hp::Welcome>(*wb));
      ASSERT_TRUE(bad.send_text(c.message));
    } else {
      open_session(bad, s, c.message);
    }
    expect_error_and_close(bad, c.code);
  }
  {
    SCOPED_TRACE("binary message");
    hc::WsClient bad;
    int status;
    std::string error;
    ASSERT_TRUE(bad.connect(s.url(), "/api/stream", std::nullopt, &status, &error));
    ASSERT_TRUE(bad.send_binary("\x01\x02\x03"));
    expect_error_and_close(bad, hp::ErrorCode::UnexpectedMessage);
  }
  // The first session was never disturbed.
  ASSERT_TRUE(good.send_text(camera(5, 45)));
  bool seen = false;
  for (int i = 0; i < 100 && !seen; ++i) {
    auto h = next_frame(good);
    ASSERT_TRUE(h);
    seen = h->camera_seq == 5;
  }
  EXPECT_TRUE(seen);
  const auto m = hc::http_request(s.url(), "GET", "/metrics");
  EXPECT_NE(m.body.find("hardline_session_errors_total 13"), std::string::npos) << m.body;
  EXPECT_TRUE(s.alive());
}

TEST(Server, AClientThatDisconnectsMidFrameCostsNothing) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  for (int i = 0; i < 3; ++i) {
    hc::WsClient ws;
    // A frame that takes a while (full SciVis, at a rate admission lets it in at), so the
    // drop lands while it renders.
    open_session(ws, s, hello("builtin:default", 320, 240, 1, R"(,"settings":{"mode":"full","shading":"scivis"})"));
    auto w = next_text(ws);
    ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
    ws.abort();
  }
  // Every session is gone again and the server serves the next one.
  const auto until = Clock::now() + 30s;
  std::string body;
  while (Clock::now() < until) {
    body = hc::http_request(s.url(), "GET", "/metrics").body;
    if (body.find("hardline_sessions 0\n") != std::string::npos) break;
    std::this_thread::sleep_for(50ms);
  }
  EXPECT_NE(body.find("hardline_sessions 0\n"), std::string::npos) << body;
  EXPECT_NE(body.find("hardline_sessions_total 3\n"), std::string::npos);
  hc::WsClient ws;
  open_session(ws, s, hello("builtin:default", 32, 24, 20, R"(,"settings":{"shading":"primary"})"));
  auto w = next_text(ws);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  EXPECT_TRUE(next_frame(ws));
}

// A raw HTTP exchange on loopback: `head` is sent as it is (with no body after it), and the
// first response header that comes back within `wait` is returned (or what came).
std::string raw_exchange(int port, const std::string& head, std::chrono::milliseconds wait = 3000ms,
                         bool until_close = false) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(uint16_t(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    return "";
  }
  (void)!write(fd, head.data(), head.size());
  std::string got;
  const auto until = Clock::now() + wait;
  while (Clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 50) <= 0) continue;
    char buf[4096];
    const ssize_t n = read(fd, buf, sizeof buf);
    if (n <= 0) break;
    got.append(buf, size_t(n));
    if (!until_close && got.find("\r\n\r\n") != std::string::npos) break;
  }
  close(fd);
  return got;
}

// An upload without the token is refused from its header: no 100 Continue, no body read.
TEST(Server, AnUploadWithoutTheTokenIsRefusedBeforeItsBodyIsRead) {
  const fs::path dir = temp_dir("early-401");
  std::ofstream(dir / "token") << "correct-horse-battery-staple-0123456789\n";
  Server s({"--token-file", (dir / "token").string(), "--no-feature-cache"});
  const std::string reply =
      raw_exchange(s.port(), "POST /api/scenes?name=big&format=ply HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                             "Content-Length: 80000000\r\nExpect: 100-continue\r\n\r\n");
  EXPECT_EQ(reply.rfind("HTTP/1.1 401", 0), 0u) << reply.substr(0, 200);
  EXPECT_EQ(reply.find("100 Continue"), std::string::npos);
  // A chunked body likewise, and a wrong token.
  const std::string chunked =
      raw_exchange(s.port(), "POST /api/scenes?name=big&format=ply HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                             "Authorization: Bearer wrong-wrong-wrong-wrong\r\nTransfer-Encoding: chunked\r\n\r\n");
  EXPECT_EQ(chunked.rfind("HTTP/1.1 401", 0), 0u) << chunked.substr(0, 200);
  // The server serves the token's holder as before.
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/api/scenes", "", std::string("correct-horse-battery-staple-0123456789")).status,
            200);
  EXPECT_TRUE(s.alive());
}

// A page on another site cannot drive the server: a foreign Origin on an upgrade or a POST,
// and a Host naming another server (DNS rebinding) are refused; the server's own origin and
// --allow-origin pass.
TEST(Server, ACrossSiteRequestOrARebindingHostIsRefused) {
  Server s({"--no-feature-cache", "--allow-origin", "https://viewer.example.org"});
  wait_ready(s, "builtin:default");
  const std::string port = std::to_string(s.port());
  auto status_of = [&](const std::string& head) {
    const std::string r = raw_exchange(s.port(), head);
    return r.size() >= 12 ? r.substr(9, 3) : r;
  };
  const std::string upgrade = "GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1:" + port +
                              "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                              "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
  EXPECT_EQ(status_of(upgrade + "Origin: http://evil.example\r\n\r\n"), "403");
  EXPECT_EQ(status_of(upgrade + "Origin: null\r\n\r\n"), "403");
  EXPECT_EQ(status_of(upgrade + "Origin: http://127.0.0.1:" + port + "\r\n\r\n"), "101") << "the viewer's own origin";
  EXPECT_EQ(status_of(upgrade + "Origin: https://viewer.example.org\r\n\r\n"), "101");
  const std::string still = R"({"scene":"builtin:default","width":16,"height":16})";
  const std::string post = "POST /api/render HTTP/1.1\r\nHost: 127.0.0.1:" + port +
                           "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(still.size()) +
                           "\r\nConnection: close\r\n";
  EXPECT_EQ(status_of(post + "Origin: http://evil.example\r\n\r\n" + still), "403");
  EXPECT_EQ(status_of(post + "\r\n" + still), "200") << "no Origin: not a browser";
  EXPECT_EQ(status_of("GET /api/scenes HTTP/1.1\r\nHost: rebind.evil.example:" + port + "\r\nConnection: close\r\n\r\n"),
            "403");
  EXPECT_EQ(status_of("GET /api/scenes HTTP/1.1\r\nHost: localhost:" + port + "\r\nConnection: close\r\n\r\n"), "200");
  EXPECT_EQ(status_of("GET /api/scenes HTTP/1.1\r\nConnection: close\r\n\r\n"), "403") << "no Host names this server";
  EXPECT_TRUE(s.alive());
}

// A HEAD gets headers only, errors included, so the next response on the connection is read
// where it starts.
TEST(Server, AHeadRequestGetsNoBodyWhateverTheAnswer) {
  Server s({"--no-feature-cache"});
  for (const std::string path : {"/healthz", "/api/scenes", "/metrics", "/nope", "/"}) {
    const std::string got = raw_exchange(s.port(),
                                         "HEAD " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"
                                         "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
                                         3000ms, true);
    const size_t end = got.find("\r\n\r\n");
    ASSERT_NE(end, std::string::npos) << path;
    EXPECT_EQ(got.compare(end + 4, 12, "HTTP/1.1 200"), 0) << path << ": a body after the HEAD's headers: " << got;
  }
  EXPECT_TRUE(s.alive());
}

TEST(Server, TokenIsRequiredOnANonLoopbackBind) {
  const fs::path dir = temp_dir("token");
  std::ofstream(dir / "token") << "correct-horse-battery-staple-0123456789\n";
  // Beyond loopback without a token: refused at start.
  {
    Server refused({}, "0.0.0.0:0");
    EXPECT_EQ(refused.port(), 0);
    EXPECT_EQ(refused.wait_exit(10s), 2);
  }
  Server s({"--token-file", (dir / "token").string(), "--no-feature-cache"}, "0.0.0.0:0");
  ASSERT_GT(s.port(), 0);
  const std::string good = "correct-horse-battery-staple-0123456789";
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/healthz").status, 200);
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/api/scenes").status, 401);
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/api/scenes", "", std::string("wrong-token-xyz")).status, 401);
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/metrics").status, 401);
  EXPECT_EQ(hc::http_request(s.url(), "POST", "/api/render", R"({"scene":"builtin:default"})").status, 401);
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/api/scenes", "", good).status, 200);
  wait_ready(s, "builtin:default", good);
  {
    hc::WsClient ws;  // a wrong header: the upgrade is refused
    int status = 0;
    std::string error;
    EXPECT_FALSE(ws.connect(s.url(), "/api/stream", std::string("wrong-token-xyz"), &status, &error));
    EXPECT_EQ(status, 401);
  }
  {
    hc::WsClient ws;  // no header, no token in hello
    open_session(ws, s, hello("builtin:default"));
    expect_error_and_close(ws, hp::ErrorCode::Unauthorized);
  }
  {
    hc::WsClient ws;  // a wrong token in hello
    open_session(ws, s, hello("builtin:default", 32, 24, 10, R"(,"token":"wrong-token-xyz")"));
    expect_error_and_close(ws, hp::ErrorCode::Unauthorized);
  }
  {
    hc::WsClient ws;  // the token in hello (what a browser does)
    open_session(ws, s, hello("builtin:default", 32, 24, 10, R"(,"token":"correct-horse-battery-staple-0123456789","settings":{"shading":"primary"})"));
    auto w = next_text(ws);
    ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
    EXPECT_TRUE(next_frame(ws));
  }
  {
    hc::WsClient ws;  // the token as a bearer header
    open_session(ws, s, hello("builtin:default", 32, 24, 10, R"(,"settings":{"shading":"primary"})"), good);
    auto w = next_text(ws);
    ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  }
  fs::remove_all(dir);
}

TEST(Server, UploadsLoadInTheBackgroundAndStayInsideTheScenesDir) {
  const fs::path dir = temp_dir("upload");
  Server s({"--scenes", dir.string(), "--max-upload-mb", "1", "--no-feature-cache"});
  ASSERT_GT(s.port(), 0);
  auto upload = [&](const std::string& query, const std::string& body) {
    return hc::http_request(s.url(), "POST", "/api/scenes?" + query, body, std::nullopt, "application/octet-stream");
  };
  const auto ok = upload("name=tetra&format=obj", kTriangleObj);
  ASSERT_EQ(ok.status, 202) << ok.body;
  wait_ready(s, "tetra");
  EXPECT_EQ(scene_entry(s, "tetra")["state"], "ready");
  EXPECT_EQ(scene_entry(s, "tetra")["origin"], "upload");
  EXPECT_TRUE(fs::exists(dir / "tetra.obj"));
  EXPECT_EQ(upload("name=tetra&format=obj", kTriangleObj).status, 409);
  ASSERT_EQ(upload("name=junk&format=ply", "ply\nthis is no ply\n").status, 202);
  wait_ready(s, "junk");
  EXPECT_EQ(scene_entry(s, "junk")["state"], "error");
  for (const char* bad : {"name=..%2F..%2Fevil&format=obj", "name=../evil&format=obj", "name=a%2Fb&format=obj",
                          "name=.hidden&format=obj", "name=builtin:x&format=obj", "format=obj"}) {
    const auto r = upload(bad, kTriangleObj);
    EXPECT_EQ(r.status, 400) << bad;
    EXPECT_NE(r.body.find("invalid_scene_name"), std::string::npos) << bad;
  }
  EXPECT_EQ(upload("name=fine&format=exe", kTriangleObj).status, 400);
  EXPECT_FALSE(fs::exists(dir.parent_path() / "evil.obj"));
  const auto big = upload("name=big&format=obj", std::string((1 << 20) + 10, 'v'));
  EXPECT_EQ(big.status, 413);
  // A render of the uploaded scene works; the bad one is refused.
  EXPECT_EQ(hc::http_request(s.url(), "POST", "/api/render", R"({"scene":"tetra","width":16,"height":16})").status, 200);
  EXPECT_EQ(hc::http_request(s.url(), "POST", "/api/render", R"({"scene":"junk","width":16,"height":16})").status, 409);
  EXPECT_TRUE(s.alive());
  fs::remove_all(dir);
}

// The server's peak resident memory (VmHWM), in bytes.
size_t peak_rss(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmHWM:", 0) == 0) return size_t(std::stoull(line.substr(6))) * 1024;
  return 0;
}

// An upload's body streams to disk: a 64 MiB one raises the server's peak memory by a small
// part of that (the whole body was held, and copied, before), one over the limit is cut off
// as it streams with nothing left on disk, and a failed load leaves no file behind.
TEST(Server, AnUploadStreamsToDiskInBoundedMemoryAndLeavesNothingWhenItFails) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "a sanitizer's shadow memory makes the peak RSS say nothing of the body";
#endif
  const fs::path dir = temp_dir("upload-stream");
  Server s({"--scenes", dir.string(), "--max-upload-mb", "80", "--no-feature-cache"});
  wait_ready(s, "builtin:default");
  std::this_thread::sleep_for(500ms);
  const size_t before = peak_rss(s.pid());
  ASSERT_GT(before, 0u);
  // Not an OpenVDB file: its load fails at the header, reading nothing more.
  const auto big = hc::http_request(s.url(), "POST", "/api/scenes?name=huge&format=vdb",
                                    std::string(size_t(64) << 20, 'x'), std::nullopt, "application/octet-stream");
  ASSERT_EQ(big.status, 202) << big.body;
  EXPECT_LT(peak_rss(s.pid()), before + (size_t(24) << 20)) << "the body was held in memory";
  wait_ready(s, "huge");
  EXPECT_EQ(scene_entry(s, "huge")["state"], "error");
  EXPECT_FALSE(fs::exists(dir / "huge.vdb")) << "a failed upload's file is removed";
  // Over the limit while streaming (chunked: no Content-Length to refuse it by).
  std::string chunked = "POST /api/scenes?name=over&format=obj HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                        "Content-Type: application/octet-stream\r\nTransfer-Encoding: chunked\r\n\r\n";
  const std::string chunk(1 << 20, 'v');
  for (int i = 0; i < 82; ++i) chunked += "100000\r\n" + chunk + "\r\n";
  chunked += "0\r\n\r\n";
  const std::string reply = raw_exchange(s.port(), chunked, 10s);
  EXPECT_EQ(reply.rfind("HTTP/1.1 413", 0), 0u) << reply.substr(0, 200);
  EXPECT_FALSE(scene_entry(s, "over").is_object() && !scene_entry(s, "over").empty()) << "no entry is left";
  for (const auto& item : fs::directory_iterator(dir)) ADD_FAILURE() << "left behind: " << item.path();
  // A form's content type (what any web page may POST) or none is refused.
  for (const std::string type : {"text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x"}) {
    const auto r = hc::http_request(s.url(), "POST", "/api/scenes?name=form&format=obj", kTriangleObj, std::nullopt, type);
    EXPECT_EQ(r.status, 400) << type;
  }
  EXPECT_EQ(hc::http_request(s.url(), "POST", "/api/render", R"({"scene":"builtin:default","width":16,"height":16})").status,
            200);
  fs::remove_all(dir);
}

// DELETE /api/scenes/NAME drops an upload and its file (token required); builtins and the
// scenes folder's files stay; the name can be uploaded again.
TEST(Server, DeleteRemovesAnUploadAndItsFileOnly) {
  const fs::path dir = temp_dir("delete");
  const std::string token = "correct-horse-battery-staple-0123456789";
  std::ofstream(dir / "token") << token << "\n";
  const fs::path scenes = dir / "scenes";
  fs::create_directories(scenes);
  std::ofstream(scenes / "kept.obj") << kTriangleObj;
  Server s({"--scenes", scenes.string(), "--token-file", (dir / "token").string(), "--no-feature-cache"});
  const auto upload = [&] {
    return hc::http_request(s.url(), "POST", "/api/scenes?name=tetra&format=obj", kTriangleObj, token,
                            "application/octet-stream");
  };
  ASSERT_EQ(upload().status, 202);
  wait_ready(s, "tetra", token);
  ASSERT_TRUE(fs::exists(scenes / "tetra.obj"));
  hc::WsClient held;  // a session on the scene keeps it until the session ends
  open_session(held, s, hello("tetra", 32, 24, 10, R"(,"settings":{"shading":"primary"})"), token);
  auto w = next_text(held);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  EXPECT_EQ(hc::http_request(s.url(), "DELETE", "/api/scenes/tetra").status, 401);
  EXPECT_EQ(hc::http_request(s.url(), "DELETE", "/api/scenes/tetra", "", token).status, 200);
  EXPECT_FALSE(fs::exists(scenes / "tetra.obj"));
  EXPECT_EQ(hc::http_request(s.url(), "POST", "/api/render", R"({"scene":"tetra","width":16,"height":16})", token).status,
            404);
  ASSERT_TRUE(held.send_text(camera(1, 75.0)));
  EXPECT_TRUE(next_frame(held)) << "the open session goes on";
  EXPECT_EQ(hc::http_request(s.url(), "DELETE", "/api/scenes/tetra", "", token).status, 404);
  EXPECT_EQ(hc::http_request(s.url(), "DELETE", "/api/scenes/kept", "", token).status, 403);
  EXPECT_EQ(hc::http_request(s.url(), "DELETE", "/api/scenes/builtin:default", "", token).status, 403);
  EXPECT_EQ(hc::http_request(s.url(), "DELETE", "/api/scenes/..%2Fkept", "", token).status, 400);
  EXPECT_TRUE(fs::exists(scenes / "kept.obj"));
  ASSERT_EQ(upload().status, 202) << "the name is free again";
  wait_ready(s, "tetra", token);
  fs::remove_all(dir);
}

// Without --scenes, uploads go to a temporary folder that goes with the server.
TEST(Server, TheTemporaryUploadFolderIsRemovedAtExit) {
  auto s = std::make_unique<Server>(std::vector<std::string>{"--no-feature-cache"});
  const std::string name = "tmpup" + std::to_string(getpid());
  ASSERT_EQ(hc::http_request(s->url(), "POST", "/api/scenes?name=" + name + "&format=obj", kTriangleObj, std::nullopt,
                             "application/octet-stream")
                .status,
            202);
  wait_ready(*s, name);
  fs::path file;
  for (const auto& item : fs::directory_iterator(fs::temp_directory_path()))
    if (item.path().filename().string().rfind("hardline-uploads-", 0) == 0 && fs::exists(item.path() / (name + ".obj")))
      file = item.path() / (name + ".obj");
  ASSERT_FALSE(file.empty());
  s.reset();  // SIGTERM, and the server exits
  EXPECT_FALSE(fs::exists(file.parent_path()));
}

// One triangle as glTF whose positions come from `uri` (36 bytes: three vec3 floats).
std::string triangle_gltf(const std::string& uri) {
  return R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
         R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
         R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",)"
         R"("min":[0,0,0],"max":[1,1,0]}],"bufferViews":[{"buffer":0,"byteLength":36}],)"
         R"("buffers":[{"uri":")" + uri + R"(","byteLength":36}]})";
}

// A glTF upload reads nothing outside itself, and a glTF in the scenes folder nothing
// outside the folder (symbolic links resolved); what a client is told of a failure carries
// no file content and no server path.
TEST(Server, AGltfReadsNoFileOutsideItsSceneOrFolder) {
  const fs::path dir = temp_dir("gltf-fs");
  const fs::path outside = temp_dir("gltf-fs-outside");
  const float tri[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::ofstream(dir / "tri.bin", std::ios::binary).write(reinterpret_cast<const char*>(tri), sizeof tri);
  std::ofstream(outside / "secret.bin", std::ios::binary).write(reinterpret_cast<const char*>(tri), sizeof tri);
  std::ofstream(dir / "inside.gltf") << triangle_gltf("tri.bin");
  std::ofstream(dir / "escape.gltf") << triangle_gltf("../" + outside.filename().string() + "/secret.bin");
  fs::create_symlink(outside / "secret.bin", dir / "link.bin");
  std::ofstream(dir / "linked.gltf") << triangle_gltf("link.bin");
  Server s({"--scenes", dir.string(), "--no-feature-cache"});
  wait_ready(s, "inside");
  EXPECT_EQ(scene_entry(s, "inside")["state"], "ready") << "a sibling file in the folder is fine";
  for (const char* name : {"escape", "linked"}) {
    wait_ready(s, name);
    EXPECT_EQ(scene_entry(s, name)["state"], "error") << name;
  }
  // An upload may not name even its own folder's files, and says nothing of what it tried.
  auto upload = [&](const std::string& name, const std::string& body) {
    return hc::http_request(s.url(), "POST", "/api/scenes?name=" + name + "&format=gltf", body, std::nullopt,
                            "application/octet-stream");
  };
  ASSERT_EQ(upload("up_escape", triangle_gltf("../../../../../../etc/hostname")).status, 202);
  ASSERT_EQ(upload("up_sibling", triangle_gltf("tri.bin")).status, 202);
  // data: URIs are self-contained: that upload loads.
  ASSERT_EQ(upload("up_data", triangle_gltf("data:application/octet-stream;base64,"
                                            "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA")).status,
            202);
  for (const char* name : {"up_escape", "up_sibling"}) {
    wait_ready(s, name);
    const json e = scene_entry(s, name);
    EXPECT_EQ(e["state"], "error") << name;
    const std::string error = e.value("error", "");
    EXPECT_EQ(error.find(dir.string()), std::string::npos) << error;
    EXPECT_EQ(error.find("/etc"), std::string::npos) << error;
    EXPECT_EQ(error.find("hostname"), std::string::npos) << error;
    EXPECT_EQ(error.find("tinygltf"), std::string::npos) << "a library's words stay in the log: " << error;
  }
  wait_ready(s, "up_data");
  EXPECT_EQ(scene_entry(s, "up_data")["state"], "ready");
  EXPECT_EQ(hc::http_request(s.url(), "POST", "/api/render", R"({"scene":"inside","width":16,"height":16})").status, 200);
  EXPECT_TRUE(s.alive());
  fs::remove_all(dir);
  fs::remove_all(outside);
}

TEST(Server, TheSessionCapRefusesWithItsCode) {
  Server s({"--max-sessions", "1", "--no-feature-cache"});
  wait_ready(s, "builtin:default");
  hc::WsClient first;
  open_session(first, s, hello("builtin:default", 32, 24, 10, R"(,"settings":{"shading":"primary"})"));
  auto w = next_text(first);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  hc::WsClient second;
  open_session(second, s, hello("builtin:default"));
  expect_error_and_close(second, hp::ErrorCode::TooManySessions);
  EXPECT_TRUE(next_frame(first));
}

// A session admitted small cannot grow unasked: a viewport or rate that admission control
// would not admit is refused (not fatal) and the session goes on as it was; one it would
// admit takes effect.
TEST(Server, AViewportOrRateChangeIsAdmittedLikeAHello) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  hc::WsClient ws;
  ASSERT_NO_FATAL_FAILURE(
      start_streaming(ws, s, hello("builtin:default", 32, 24, 60, R"(,"settings":{"shading":"primary"})")));
  const auto expect_refused = [&](const std::string& change) {
    ASSERT_TRUE(ws.send_text(change));
    auto m = next_text(ws);
    ASSERT_TRUE(m);
    const auto* e = std::get_if<hp::ErrorMessage>(&*m);
    ASSERT_NE(e, nullptr) << hp::to_json(*m);
    EXPECT_EQ(e->code, hp::ErrorCode::LimitExceeded) << e->message;
    EXPECT_FALSE(e->fatal);
  };
  expect_refused(R"({"type":"viewport","width":4096,"height":4096})");  // its least frame is far over 16.7 ms
  ASSERT_TRUE(ws.send_text(camera(1, 75.0)));
  auto f = next_frame(ws);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->width, 32u) << "the session keeps its size";
  ASSERT_TRUE(ws.send_text(R"({"type":"viewport","width":48,"height":32})"));
  for (int i = 0; i < 20 && f && f->width != 48u; ++i) f = next_frame(ws);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->width, 48u) << "an admissible change takes effect";
  EXPECT_EQ(f->height, 32u);
}

// A full-quality mode traces every pixel of every frame, and AO samples multiply a pixel's
// rays: a settings change to either is admitted like a hello (refused, not fatal, when its
// frames cannot fit), and a frame rate that affords it lets the mode in.
TEST(Server, AFullQualityModeOrMoreAOIsAdmittedLikeAHello) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  hc::WsClient ws;
  ASSERT_NO_FATAL_FAILURE(
      start_streaming(ws, s, hello("builtin:default", 320, 240, 60, R"(,"settings":{"shading":"primary"})")));
  // The first error message after `change`, skipping stats.
  const auto refusal = [&](const std::string& change) -> std::optional<hp::ErrorMessage> {
    if (!ws.send_text(change)) return std::nullopt;
    for (auto m = next_text(ws); m; m = next_text(ws))
      if (const auto* e = std::get_if<hp::ErrorMessage>(&*m)) return *e;
    return std::nullopt;
  };
  auto e = refusal(R"({"type":"settings","mode":"full","shading":"scivis","ao_samples":256})");
  ASSERT_TRUE(e);
  EXPECT_EQ(e->code, hp::ErrorCode::LimitExceeded) << e->message;
  EXPECT_FALSE(e->fatal);
  EXPECT_NE(e->message.find("full-quality frame needs"), std::string::npos) << e->message;
  e = refusal(R"({"type":"settings","shading":"scivis","ao_samples":256})");
  ASSERT_TRUE(e);
  EXPECT_EQ(e->code, hp::ErrorCode::LimitExceeded) << e->message;
  ASSERT_TRUE(ws.send_text(camera(1, 75.0)));
  ASSERT_TRUE(next_frame(ws)) << "the session goes on as it was";
  // At 2 fps a 320x240 full frame of the primary look fits its 500 ms: no refusal, frames.
  ASSERT_TRUE(ws.send_text(R"({"type":"settings","mode":"full","fps":2})"));
  ASSERT_TRUE(ws.send_text(camera(2, 80.0)));
  const auto until = Clock::now() + 3s;
  int frames = 0;
  while (Clock::now() < until) {
    auto m = ws.read(std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()));
    if (m.kind == Kind::Binary) ++frames;
    if (m.kind == Kind::Text) {
      auto parsed = hp::parse_server_message(m.data);
      EXPECT_FALSE(std::holds_alternative<hp::ErrorMessage>(parsed)) << m.data;
    }
    if (m.kind != Kind::Binary && m.kind != Kind::Text) break;
  }
  EXPECT_GT(frames, 0);
}

// Sockets that never say hello take no session slot (a stranger's idle sockets used to fill
// them), and are closed once the hello timeout passes; the token's holder is served meanwhile.
TEST(Server, IdleSocketsWithoutHelloTakeNoSlotAndAreClosed) {
  const fs::path dir = temp_dir("idle");
  std::ofstream(dir / "token") << "correct-horse-battery-staple-0123456789\n";
  Server s({"--max-sessions", "2", "--hello-timeout-s", "2", "--token-file", (dir / "token").string(),
            "--no-feature-cache"});
  const std::string token = "correct-horse-battery-staple-0123456789";
  wait_ready(s, "builtin:default", token);
  std::vector<std::unique_ptr<hc::WsClient>> idle;
  for (int i = 0; i < 8; ++i) {  // no token in the upgrade, no hello: the browser's way, stalled
    auto ws = std::make_unique<hc::WsClient>();
    int status = 0;
    std::string error;
    ASSERT_TRUE(ws->connect(s.url(), "/api/stream", std::nullopt, &status, &error)) << status << " " << error;
    idle.push_back(std::move(ws));
  }
  hc::WsClient real;
  open_session(real, s,
               hello("builtin:default", 32, 24, 10, R"(,"token":")" + token + R"(","settings":{"shading":"primary"})"));
  auto w = next_text(real);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w)) << "the idle sockets hold no slot";
  EXPECT_TRUE(next_frame(real));
  // Past the timeout each idle socket gets unexpected_message and is closed.
  for (auto& ws : idle) expect_error_and_close(*ws, hp::ErrorCode::UnexpectedMessage);
  ASSERT_TRUE(real.send_text(camera(1, 75.0)));
  EXPECT_TRUE(next_frame(real)) << "the real session goes on";
  EXPECT_TRUE(s.alive());
}

// One peer cannot take every connection: past --max-connections-per-address its new ones are
// closed unread, and once it lets one go the next is served.
TEST(Server, OneAddressCannotHoldMoreThanItsConnections) {
  Server s({"--max-connections-per-address", "3", "--no-feature-cache"});
  ASSERT_GT(s.port(), 0);
  const auto connect_raw = [&] {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(uint16_t(s.port()));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    return fd;
  };
  std::vector<int> held;
  for (int i = 0; i < 3; ++i) held.push_back(connect_raw());
  std::this_thread::sleep_for(200ms);  // the server has accepted them
  EXPECT_EQ(raw_exchange(s.port(), "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"), "")
      << "a fourth connection from the same address is closed unread";
  close(held.back());
  held.pop_back();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(raw_exchange(s.port(), "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").rfind("HTTP/1.1 200", 0), 0u);
  for (int fd : held) close(fd);
  EXPECT_TRUE(s.alive());
}

// Guessing the token: past --token-failures wrong ones, every request that needs the token
// is refused (the right one too, so a right guess is not told apart) with 429 rate_limited
// and Retry-After, over HTTP and in hello, until the lockout ends.
TEST(Server, WrongTokensLockTheAddressOutForAWhile) {
  const fs::path dir = temp_dir("lockout");
  const std::string good = "correct-horse-battery-staple-0123456789";
  std::ofstream(dir / "token") << good << "\n";
  Server s({"--token-file", (dir / "token").string(), "--token-failures", "3", "--token-lockout-s", "3",
            "--no-feature-cache"});
  wait_ready(s, "builtin:default", good);
  const std::string wrong = "wrong-wrong-wrong-wrong-wrong-wrong-00";
  for (int i = 0; i < 3; ++i) EXPECT_EQ(hc::http_request(s.url(), "GET", "/api/scenes", "", wrong).status, 401);
  const std::string reply = raw_exchange(
      s.port(), "GET /api/scenes HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + good + "\r\n\r\n");
  EXPECT_EQ(reply.rfind("HTTP/1.1 429", 0), 0u) << reply.substr(0, 200);
  EXPECT_NE(reply.find("Retry-After: "), std::string::npos) << reply.substr(0, 400);
  {
    hc::WsClient ws;  // the right token in hello: refused too, with its own close code
    open_session(ws, s, hello("builtin:default", 32, 24, 10, R"(,"token":")" + good + R"(")"));
    expect_error_and_close(ws, hp::ErrorCode::RateLimited);
  }
  EXPECT_EQ(hc::http_request(s.url(), "GET", "/healthz").status, 200) << "what needs no token is served";
  const auto until = Clock::now() + 10s;
  int status = 0;
  while (Clock::now() < until && (status = hc::http_request(s.url(), "GET", "/api/scenes", "", good).status) == 429)
    std::this_thread::sleep_for(250ms);
  EXPECT_EQ(status, 200) << "the lockout ends";
  fs::remove_all(dir);
}

// Behind a reverse proxy every client has the proxy's address: a --trusted-proxy's
// connections are its own to limit, and wrong tokens count against the client its
// X-Forwarded-For names, so one guesser does not lock every client out.
TEST(Server, BehindATrustedProxyTheForwardedClientIsLockedOutNotEveryone) {
  const fs::path dir = temp_dir("proxy");
  const std::string good = "correct-horse-battery-staple-0123456789";
  std::ofstream(dir / "token") << good << "\n";
  Server s({"--token-file", (dir / "token").string(), "--trusted-proxy", "127.0.0.1", "--token-failures", "2",
            "--max-connections-per-address", "2", "--no-feature-cache"});
  ASSERT_GT(s.port(), 0);
  const auto get = [&](const std::string& client, const std::string& token) {
    const std::string reply =
        raw_exchange(s.port(), "GET /api/scenes HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nX-Forwarded-For: " +
                                   client + "\r\nAuthorization: Bearer " + token + "\r\n\r\n");
    return reply.substr(9, 3);
  };
  EXPECT_EQ(get("203.0.113.5", "wrong-wrong-wrong-wrong-wrong-wrong-00"), "401");
  EXPECT_EQ(get("192.0.2.1, 203.0.113.5", "wrong-wrong-wrong-wrong-wrong-wrong-00"), "401") << "the last entry counts";
  EXPECT_EQ(get("203.0.113.5", good), "429");
  EXPECT_EQ(get("198.51.100.7", good), "200") << "another client of the proxy is served";
  std::vector<std::unique_ptr<hc::WsClient>> held;  // more than 2 connections from the proxy's address
  for (int i = 0; i < 4; ++i) {
    held.push_back(std::make_unique<hc::WsClient>());
    int status = 0;
    std::string error;
    ASSERT_TRUE(held.back()->connect(s.url(), "/api/stream", good, &status, &error)) << i << " " << status << " " << error;
  }
  EXPECT_EQ(get("198.51.100.7", good), "200");
  fs::remove_all(dir);
}

// Every attack of the abuse harness (hardline-client abuse, the soak test's second client)
// gets the refusal it expects, while a real session on the same server goes on streaming.
TEST(Server, EveryAttackOfTheAbuseHarnessIsRefusedAndASessionGoesOn) {
  const fs::path dir = temp_dir("abuse");
  const std::string token = "correct-horse-battery-staple-0123456789";
  std::ofstream(dir / "token") << token << "\n";
  Server s({"--token-file", (dir / "token").string(), "--no-feature-cache"});
  wait_ready(s, "builtin:default", token);
  hc::WsClient real;
  open_session(real, s, hello("builtin:default", 32, 24, 10, R"(,"settings":{"shading":"primary"})"), token);
  auto w = next_text(real);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  hc::AbuseOptions o;
  o.url = s.url();
  o.token = token;
  o.duration_s = 1.0;  // one round of every attack
  const json report = hc::run_abuse(o);
  EXPECT_GE(report["rounds"].get<int>(), 1);
  EXPECT_EQ(report["attacks"].size(), 13u) << report.dump(2);
  EXPECT_TRUE(report["unexpected"].empty()) << report.dump(2);
  ASSERT_TRUE(real.send_text(camera(1, 75.0)));
  EXPECT_TRUE(next_frame(real)) << "the real session goes on";
  EXPECT_TRUE(s.alive());
  fs::remove_all(dir);
}

// A port already taken is an error with exit code 1, not an abort (a background thread was
// left joinable when binding threw), and the server holding the port keeps serving.
TEST(Server, APortInUseExitsWithAnErrorAndTheHolderKeepsServing) {
  Server holder({"--no-feature-cache"});
  ASSERT_GT(holder.port(), 0);
  Server second({"--no-feature-cache"}, "127.0.0.1:" + std::to_string(holder.port()));
  EXPECT_EQ(second.wait_exit(20s), 1);
  EXPECT_EQ(hc::http_request(holder.url(), "GET", "/healthz").status, 200);
}

// A client that stopped reading keeps its frame in flight through SIGTERM: the server still
// exits 0, its teardown waiting for the session's thread before the connections' io_context
// goes (the thread used to outlive it; scripts/test.sh --sanitize address checks the order).
TEST(Server, SigtermWithAClientThatStoppedReadingExitsCleanly) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  hc::WsClient stalled;
  open_session(stalled, s, hello("builtin:default", 1024, 768, 30, R"(,"settings":{"shading":"primary","encoding":"png"})"));
  auto w = next_text(stalled);
  ASSERT_TRUE(w && std::holds_alternative<hp::Welcome>(*w));
  for (int i = 0; i < 200; ++i) ASSERT_TRUE(stalled.send_text(camera(uint64_t(i + 1), i * 1.5)));  // new views, never read
  std::this_thread::sleep_for(3s);  // the socket's buffers fill with frames nobody reads
  kill(s.pid(), SIGTERM);
  EXPECT_EQ(s.wait_exit(40s), 0);
}

TEST(Server, SigtermFinishesFramesClosesSessionsWithGoingAwayAndExitsZero) {
  Server s({"--no-feature-cache"});
  wait_ready(s, "builtin:default");
  hc::WsClient ws;
  ASSERT_NO_FATAL_FAILURE(
      start_streaming(ws, s, hello("builtin:default", 64, 48, 30, R"(,"settings":{"shading":"fast"})")));
  ASSERT_TRUE(ws.send_text(camera(1, 50)));
  kill(s.pid(), SIGTERM);
  hc::WsClient::Message m;
  for (int i = 0; i < 100; ++i) {
    m = ws.read(20s);
    if (m.kind != Kind::Binary && m.kind != Kind::Text) break;
  }
  ASSERT_EQ(m.kind, Kind::Closed) << m.data;
  EXPECT_EQ(m.close_code, 1001);
  EXPECT_EQ(s.wait_exit(20s), 0);
}
