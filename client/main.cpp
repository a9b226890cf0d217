// hardline-client: a still over HTTP (render), many (stills) and the load-test harness (load). Depends on
// the protocol library and Beast (net.cpp), never on the engine.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <atomic>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "abuse.h"
#include "cli/args.h"
#include "net.h"
#include "protocol/messages.h"
#include "protocol/percentile.h"

namespace hc = hardline::client;
namespace hp = hardline::protocol;
using hardline::CliArgs;
using hardline::UsageError;
using hardline::parse_numbers;
using nlohmann::json;

namespace {

const char* kUsage =
    "usage: hardline-client <command> [options]\n"
    "\n"
    "  render --url URL --scene NAME [--orbit AZ,EL,DIST | --camera EX,EY,EZ,TX,TY,TZ,UX,UY,UZ]\n"
    "         [--fov DEG] --width W --height H [--deadline-ms D] [--mode M] [--shading S]\n"
    "         -o FILE.png|.jpg        a still over POST /api/render; prints its stats (JSON)\n"
    "  load   --url URL --scene NAME --sessions N --fps F --duration S [--width W --height H]\n"
    "         [--deadline-ms D] [--mode M] [--shading S] [--report-rss]\n"
    "                                 N streaming sessions, each an orbiting camera; prints a\n"
    "                                 JSON report (achieved fps, server frame time, share\n"
    "                                 within deadline + 1 ms, latency, bytes/s, refusals)\n"
    "  stills --url URL --scene NAME --deadline-ms D --count N [--concurrency C]\n"
    "         [--format jpeg|png] [--width W --height H] [--seed S]\n"
    "                                 N stills of random orbit views over POST /api/render, C at\n"
    "                                 a time; prints a JSON report (share within deadline + 1 ms\n"
    "                                 by the server's frame time and by the client's request to\n"
    "                                 last byte, percentiles, traced share, refusals)\n"
    "  scenes --url URL               the server's scenes and their state (JSON)\n"
    "  abuse  --url URL --duration S  the attacks of issue #25 in a loop, each round from\n"
    "                                 another loopback address; prints a JSON report and\n"
    "                                 exits 1 if any answer was not the refusal it expects\n"
    "\n"
    "  --token-file F                 bearer token for servers that want one\n"
    "  --wait-s S                     wait up to S seconds for the scene to be ready (default 60)\n";


std::optional<std::string> token_of(const CliArgs& args) {
  if (!args.has("token-file")) return std::nullopt;
  std::ifstream f(args.get_or("token-file", ""));
  if (!f) throw UsageError("--token-file " + args.get_or("token-file", "") + ": cannot read");
  std::string line;
  std::getline(f, line);
  const auto b = line.find_first_not_of(" \t\r\n");
  const auto e = line.find_last_not_of(" \t\r\n");
  return b == std::string::npos ? std::string() : line.substr(b, e - b + 1);
}

hp::RenderSettings settings_of(const CliArgs& args) {
  hp::RenderSettings s;
  if (args.has("mode")) s.mode = args.get_or("mode", "");
  if (args.has("shading")) s.shading = args.get_or("shading", "");
  return s;
}

std::string error_text(const hc::HttpResult& r) {
  try {
    const json j = json::parse(r.body);
    return j.at("error").at("code").get<std::string>() + ": " + j.at("error").at("message").get<std::string>();
  } catch (...) {
    return "HTTP " + std::to_string(r.status);
  }
}

// Waits until the scene is listed as ready; throws with the listing's error otherwise.
void wait_for_scene(const hc::Url& url, const std::string& scene, const std::optional<std::string>& token, double wait_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(int64_t(wait_s * 1000));
  for (;;) {
    const hc::HttpResult r = hc::http_request(url, "GET", "/api/scenes", "", token);
    if (r.status != 200) throw std::runtime_error("GET /api/scenes: " + error_text(r));
    bool found = false;
    const json listing = json::parse(r.body);
    for (const json& s : listing.at("scenes")) {
      if (s.at("name") != scene) continue;
      found = true;
      if (s.at("state") == "ready") return;
      if (s.at("state") == "error") throw std::runtime_error("scene '" + scene + "' failed to load: " + s.value("error", ""));
    }
    if (!found) throw std::runtime_error("the server has no scene '" + scene + "'");
    if (std::chrono::steady_clock::now() > until) throw std::runtime_error("scene '" + scene + "' is not ready in time");
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

using hardline::protocol::percentile;
double round3(double x) { return std::round(x * 1000.0) / 1000.0; }

int render(const CliArgs& args) {
  const hc::Url url = hc::parse_url(args.required("url"));
  const auto token = token_of(args);
  const std::string out = args.required("out");
  hp::RenderRequest r;
  r.scene = args.required("scene");
  r.width = args.get_int("width", 1024, 1, 1 << 20);
  r.height = args.get_int("height", 768, 1, 1 << 20);
  if (args.has("deadline-ms")) r.deadline_ms = args.get_double("deadline-ms", 0, 0, 1e9);
  const std::string ext = out.size() >= 4 ? out.substr(out.rfind('.') == std::string::npos ? 0 : out.rfind('.')) : "";
  r.format = (ext == ".jpg" || ext == ".jpeg") ? hp::Encoding::Jpeg : hp::Encoding::Png;
  if (ext != ".jpg" && ext != ".jpeg" && ext != ".png") throw UsageError("-o wants FILE.png or FILE.jpg");
  const double fov = args.get_double("fov", 40.0, 0.0, 180.0);
  if (args.has("orbit") && args.has("camera")) throw UsageError("give --orbit or --camera, not both");
  if (args.has("camera")) {
    const auto v = parse_numbers(args.get_or("camera", ""), 9, "--camera");
    r.camera = hp::LookAtCamera{{v[0], v[1], v[2]}, {v[3], v[4], v[5]}, {v[6], v[7], v[8]}, fov};
  } else {
    const auto v = parse_numbers(args.get_or("orbit", "30,20,2.5"), 3, "--orbit");
    r.camera = hp::OrbitCamera{v[0], v[1], v[2], fov};
  }
  r.settings = settings_of(args);
  wait_for_scene(url, r.scene, token, args.get_double("wait-s", 60, 0, 3600));
  const hc::HttpResult res = hc::http_request(url, "POST", "/api/render", hp::to_json(r), token);
  if (res.status != 200) {
    std::fprintf(stderr, "hardline-client render: %s\n", error_text(res).c_str());
    return 1;
  }
  std::ofstream f(out, std::ios::binary);
  f.write(res.body.data(), std::streamsize(res.body.size()));
  if (!f) throw std::runtime_error("cannot write " + out);
  json stats{{"out", out}, {"bytes", res.body.size()}};
  for (const auto& [k, v] : res.headers)
    if (k.rfind("x-hardline-", 0) == 0) stats[k.substr(11)] = v;
  std::printf("%s\n", stats.dump(2).c_str());
  return 0;
}

json figures(const std::vector<const hc::FrameRecord*>& frames, double active_s, double fallback_deadline) {
  std::vector<double> ft, lat;
  uint64_t within = 0, bytes = 0, deadline_frames = 0;
  for (const auto* f : frames) {
    ft.push_back(f->frame_ms);
    if (f->latency_ms >= 0.0) lat.push_back(f->latency_ms);
    bytes += f->bytes;
    const double d = f->deadline_ms > 0 ? f->deadline_ms : fallback_deadline;
    if (f->deadline_ms > 0) {
      ++deadline_frames;
      if (f->frame_ms <= d + 1.0) ++within;
    }
  }
  return {{"frames", frames.size()},
          {"achieved_fps", active_s > 0 ? round3(double(frames.size()) / active_s) : 0.0},
          // Unrounded, with the count beside it: 898 of 899 is not 0.999.
          {"within_deadline_1ms", deadline_frames ? double(within) / double(deadline_frames) : 0.0},
          {"late_frames", deadline_frames - within},
          {"server_frame_ms",
           {{"p50", round3(percentile(ft, 0.5))},
            {"p99", round3(percentile(ft, 0.99))},
            {"max", ft.empty() ? 0.0 : round3(*std::max_element(ft.begin(), ft.end()))}}},
          {"latency_ms", {{"p50", round3(percentile(lat, 0.5))}, {"p99", round3(percentile(lat, 0.99))}}},
          {"bytes_per_s", active_s > 0 ? std::round(double(bytes) / active_s) : 0.0}};
}

// The server's resident memory from its /metrics (process_resident_memory_bytes).
double server_rss(const hc::Url& url, const std::optional<std::string>& token) {
  const hc::HttpResult r = hc::http_request(url, "GET", "/metrics", "", token);
  const std::string key = "\nprocess_resident_memory_bytes ";
  const size_t at = r.body.find(key);
  if (r.status != 200 || at == std::string::npos) throw std::runtime_error("no process_resident_memory_bytes in /metrics");
  return std::strtod(r.body.c_str() + at + key.size(), nullptr);
}

int load(const CliArgs& args) {
  hc::LoadOptions o;
  o.url = hc::parse_url(args.required("url"));
  o.token = token_of(args);
  o.scene = args.required("scene");
  o.sessions = args.get_int("sessions", 1, 1, 4096);
  o.fps = args.get_double("fps", 30, 0.1, 1000);
  o.duration_s = args.get_double("duration", 10, 0.1, 86400);
  o.width = args.get_int("width", 640, 1, 1 << 20);
  o.height = args.get_int("height", 480, 1, 1 << 20);
  if (args.has("deadline-ms")) o.deadline_ms = args.get_double("deadline-ms", 0, 0, 1e9);
  o.settings = settings_of(args);
  wait_for_scene(o.url, o.scene, o.token, args.get_double("wait-s", 60, 0, 3600));
  const bool report_rss = args.has("report-rss");
  // "Start" is once the sessions stream (a tenth of the run, at most 30 s): their buffers and
  // warm caches are what a session costs, not growth.
  double rss_start = 0.0;
  std::thread rss_sampler;
  if (report_rss)
    rss_sampler = std::thread([&] {
      std::this_thread::sleep_for(std::chrono::duration<double>(std::min(30.0, o.duration_s / 10.0)));
      try {
        rss_start = server_rss(o.url, o.token);
      } catch (const std::exception&) {
      }
    });
  const std::vector<hc::SessionRecord> records = hc::run_load(o);
  if (rss_sampler.joinable()) rss_sampler.join();
  const double rss_end = report_rss ? server_rss(o.url, o.token) : 0.0;

  json per = json::array();
  std::vector<const hc::FrameRecord*> all;
  int refused = 0, admitted = 0;
  uint64_t errors = 0;
  double fps_sum = 0.0, active_sum = 0.0;
  std::map<std::string, int> error_kinds, refusal_reasons;
  for (const auto& r : records) {
    std::vector<const hc::FrameRecord*> frames;
    for (const auto& f : r.frames) frames.push_back(&f);
    json s = figures(frames, r.active_s, r.deadline_ms);
    s["session"] = r.index;
    s["refused"] = r.refused;
    if (r.refused) {
      s["refusal"] = r.refusal;
      ++refusal_reasons[r.refusal];
    }
    s["errors"] = r.errors;
    s["camera_updates"] = r.camera_updates;
    per.push_back(s);
    if (r.refused) ++refused;
    if (r.welcomed) {
      ++admitted;
      fps_sum += s["achieved_fps"].get<double>();
      active_sum += r.active_s;
    }
    for (const auto& e : r.errors)
      if (!r.refused) ++errors, ++error_kinds[e];
    all.insert(all.end(), frames.begin(), frames.end());
  }
  const double mean_active = admitted ? active_sum / admitted : o.duration_s;
  json report = figures(all, mean_active, o.deadline_ms.value_or(1000.0 / o.fps));
  report["achieved_fps"] = admitted ? round3(fps_sum / admitted) : 0.0;  // per session, averaged
  report["total_fps"] = round3(mean_active > 0 ? double(all.size()) / mean_active : 0.0);
  report["bytes_per_s"] = std::round(report["bytes_per_s"].get<double>());
  json out{{"scene", o.scene},
           {"url", args.get_or("url", "")},
           {"sessions", o.sessions},
           {"admitted", admitted},
           {"refused", refused},
           {"requested_fps", o.fps},
           {"duration_s", o.duration_s},
           {"width", o.width},
           {"height", o.height},
           {"deadline_ms", o.deadline_ms ? *o.deadline_ms : 1000.0 / o.fps},
           {"refusals", refusal_reasons},
           {"errors", errors},
           {"error_kinds", error_kinds}};
  for (auto it = report.begin(); it != report.end(); ++it) out[it.key()] = it.value();
  if (report_rss) {
    out["rss_start_bytes"] = rss_start;
    out["rss_end_bytes"] = rss_end;
    out["rss_growth"] = rss_start > 0 ? round3(rss_end / rss_start - 1.0) : 0.0;
  }
  out["per_session"] = per;
  std::printf("%s\n", out.dump(2).c_str());
  return errors == 0 ? 0 : 1;
}

// One still of the `stills` run: what the server said and what the client saw.
struct StillRecord {
  int status = 0;
  double server_ms = 0.0, client_ms = 0.0, traced_share = 0.0;
  std::string error;           // the error code of a refusal
  double least_deadline_ms = 0.0;  // deadline_too_short's figure
};

StillRecord one_still(const hc::Url& url, const hp::RenderRequest& r, const std::optional<std::string>& token) {
  StillRecord rec;
  const auto t0 = std::chrono::steady_clock::now();
  const hc::HttpResult res = hc::http_request(url, "POST", "/api/render", hp::to_json(r), token);
  rec.client_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  rec.status = res.status;
  auto header = [&](const char* name) {
    auto it = res.headers.find(name);
    return it == res.headers.end() ? 0.0 : std::strtod(it->second.c_str(), nullptr);
  };
  if (res.status == 200) {
    rec.server_ms = header("x-hardline-frame-ms");
    rec.traced_share = header("x-hardline-traced-share");
    return rec;
  }
  try {
    const json j = json::parse(res.body).at("error");
    rec.error = j.at("code").get<std::string>();
    rec.least_deadline_ms = j.value("least_deadline_ms", 0.0);
  } catch (...) {
    rec.error = "http_" + std::to_string(res.status);
  }
  return rec;
}

int stills(const CliArgs& args) {
  const hc::Url url = hc::parse_url(args.required("url"));
  const auto token = token_of(args);
  hp::RenderRequest base;
  base.scene = args.required("scene");
  base.width = args.get_int("width", 1024, 1, 1 << 20);
  base.height = args.get_int("height", 768, 1, 1 << 20);
  const double deadline = args.get_double("deadline-ms", 33.3, 0.001, 1e9);
  base.deadline_ms = deadline;
  const std::string format = args.get_or("format", "jpeg");
  if (format != "jpeg" && format != "png") throw UsageError("--format wants jpeg or png");
  base.format = format == "png" ? hp::Encoding::Png : hp::Encoding::Jpeg;
  base.settings = settings_of(args);
  const int count = args.get_int("count", 100, 1, 10'000'000);
  const int concurrency = args.get_int("concurrency", 1, 1, 256);
  const uint32_t seed = uint32_t(args.get_int("seed", 1, 0, 1 << 30));
  wait_for_scene(url, base.scene, token, args.get_double("wait-s", 60, 0, 3600));

  std::vector<StillRecord> records(static_cast<size_t>(count));
  std::atomic<int> next{0};
  std::mutex failure_mutex;
  std::string failure;
  auto worker = [&] {
    for (int i; (i = next++) < count;) {
      std::mt19937 rng(seed * 2654435761u + uint32_t(i));  // the i-th view whatever thread takes it
      std::uniform_real_distribution<double> az(0.0, 360.0), el(-30.0, 60.0), dist(2.0, 3.5);
      hp::RenderRequest r = base;
      r.camera = hp::OrbitCamera{az(rng), el(rng), dist(rng), 40.0};
      try {
        records[size_t(i)] = one_still(url, r, token);
        // An overloaded server says when to come back; a closed loop that asked again at once
        // would only measure how fast it refuses. One deadline's pause keeps the pressure on.
        if (records[size_t(i)].status == 429)
          std::this_thread::sleep_for(std::chrono::microseconds(int64_t(deadline * 1000.0)));
      } catch (const std::exception& e) {
        std::lock_guard lock(failure_mutex);
        failure = e.what();
        records[size_t(i)].error = "network";
      }
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::thread> threads;
  for (int c = 0; c < concurrency; ++c) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::vector<double> server, client, share;
  std::map<std::string, int> refusals;
  double least = 0.0;
  int within = 0, client_within = 0;
  for (const StillRecord& r : records) {
    if (r.status != 200) {
      ++refusals[r.error];
      if (r.least_deadline_ms > 0.0) least = least > 0.0 ? std::min(least, r.least_deadline_ms) : r.least_deadline_ms;
      continue;
    }
    server.push_back(r.server_ms);
    client.push_back(r.client_ms);
    share.push_back(r.traced_share);
    within += r.server_ms <= deadline + 1.0;
    client_within += r.client_ms <= deadline + 1.0;
  }
  auto figures = [](const std::vector<double>& v) {
    return json{{"p50", round3(percentile(v, 0.5))}, {"p99", round3(percentile(v, 0.99))},
                {"p999", round3(percentile(v, 0.999))}, {"max", v.empty() ? 0.0 : round3(*std::max_element(v.begin(), v.end()))}};
  };
  const double served = double(server.size());
  json out{{"scene", base.scene},
           {"url", args.get_or("url", "")},
           {"width", base.width},
           {"height", base.height},
           {"format", format},
           {"deadline_ms", deadline},
           {"count", count},
           {"concurrency", concurrency},
           {"served", server.size()},
           {"refused", count - int(server.size())},
           {"refusals", refusals},
           // Unrounded with the counts beside them: 998 of 999 is not 0.999.
           {"within_deadline_1ms", served > 0 ? double(within) / served : 0.0},
           {"late", int(server.size()) - within},
           {"client_within_deadline_1ms", served > 0 ? double(client_within) / served : 0.0},
           {"client_late", int(server.size()) - client_within},
           {"server_frame_ms", figures(server)},
           {"client_ms", figures(client)},
           {"traced_share", {{"p50", percentile(share, 0.5)}, {"min", share.empty() ? 0.0 : *std::min_element(share.begin(), share.end())}}},
           {"stills_per_s", round3(served / std::max(1e-9, wall_s))}};
  if (least > 0.0) out["least_deadline_ms"] = least;
  if (!failure.empty()) out["network_error"] = failure;
  std::printf("%s\n", out.dump(2).c_str());
  return refusals.count("network") ? 1 : 0;
}

int scenes(const CliArgs& args) {
  const hc::Url url = hc::parse_url(args.required("url"));
  const hc::HttpResult r = hc::http_request(url, "GET", "/api/scenes", "", token_of(args));
  if (r.status != 200) {
    std::fprintf(stderr, "hardline-client scenes: %s\n", error_text(r).c_str());
    return 1;
  }
  std::printf("%s\n", json::parse(r.body).dump(2).c_str());
  return 0;
}

int abuse(const CliArgs& args) {
  hc::AbuseOptions o;
  o.url = hc::parse_url(args.required("url"));
  o.token = token_of(args);
  o.duration_s = args.get_double("duration", 60, 1, 86400);
  const json report = hc::run_abuse(o);
  std::printf("%s\n", report.dump(2).c_str());
  return report["unexpected"].empty() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  try {
    const std::set<std::string> common{"url", "token-file", "wait-s"};
    auto with = [&](std::set<std::string> extra) {
      extra.insert(common.begin(), common.end());
      return extra;
    };
    auto args = [&](const std::set<std::string>& options, const std::set<std::string>& flags = {}) {
      return CliArgs(argc, argv, 2, options, flags, {{"-o", "out"}});
    };
    if (command == "render")
      return render(args(with({"scene", "orbit", "camera", "fov", "width", "height", "deadline-ms", "out", "mode",
                               "shading"})));
    if (command == "load")
      return load(args(with({"scene", "sessions", "fps", "duration", "width", "height", "deadline-ms", "mode",
                             "shading"}),
                       {"report-rss"}));
    if (command == "stills")
      return stills(args(with({"scene", "deadline-ms", "count", "concurrency", "format", "width", "height", "seed",
                               "mode", "shading"})));
    if (command == "scenes") return scenes(args(common));
    if (command == "abuse") return abuse(args(with({"duration"})));
    std::fprintf(stderr, "hardline-client: unknown command '%s'\n\n%s", command.c_str(), kUsage);
    return 2;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "hardline-client %s: %s\n(see hardline-client --help)\n", command.c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hardline-client %s: error: %s\n", command.c_str(), e.what());
    return 1;
  }
}
