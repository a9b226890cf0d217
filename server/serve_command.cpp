// `hardline serve`: the render service (PROTOCOL.md). Scenes stay resident; HTTP stills,
// WebSocket streaming sessions, metrics, health, on one port.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include <tbb/global_control.h>

#include "auth.h"
#include "cli_args.h"
#include "common/frame_memory.h"
#include "common/threads.h"
#include "commands.h"
#include "frame_renderer.h"
#include "http_server.h"
#include "metrics.h"
#include "scene_registry.h"
#include "session.h"

namespace hardline {

namespace {

const char* kServeUsage =
    "usage: hardline serve [options]\n"
    "\n"
    "  --listen HOST:PORT     address to listen on (default 127.0.0.1:8080; port 0 picks a free\n"
    "                         one; the bound address is printed as 'listening on HOST:PORT')\n"
    "  --scenes DIR           load every .gltf .glb .ply .obj .off .stl .vdb in DIR at start (named\n"
    "                         by file stem); uploads are stored there\n"
    "  --token-file F         bearer token (first line of F, >= 32 characters): required on every\n"
    "                         endpoint but /healthz and the viewer; mandatory when the bound\n"
    "                         address is not loopback\n"
    "  --public-host H,...    names the server is reached by (a reverse proxy's); requests\n"
    "                         naming another Host than these, an IP or localhost get 403\n"
    "  --allow-origin O,...   other origins (http[s]://host[:port]) whose pages may upgrade to\n"
    "                         a session or send POST/DELETE; the server's own always may\n"
    "  --threads N            render threads (default: all cores)\n"
    "  --max-sessions N       streaming sessions at once (default 16)\n"
    "  --max-load P           percent of the machine admission control hands out to sessions\n"
    "                         sharing it, by their measured least cost (default 40)\n"
    "  --max-upload-mb N      scene upload size limit (default 256)\n"
    "  --still-memory-mb N    memory idle warm sessions for stills may keep (default 2048);\n"
    "                         a still of a look with none warm starts cold and may be late\n"
    "  --max-scenes N         resident scenes (default 64)\n"
    "  --io-threads N         network threads (default 2)\n"
    "  --hello-timeout-s S    close a WebSocket that sends no valid hello within S s (default 10)\n"
    "  --max-connections N    connections at once, all clients together (default 256)\n"
    "  --max-connections-per-address N\n"
    "                         connections one client address (an IPv6 /64) may hold; 0: any\n"
    "                         (default 64; behind a reverse proxy, set the proxy's instead)\n"
    "  --token-failures N     wrong tokens an address may send before it is locked out\n"
    "                         (default 10)\n"
    "  --token-lockout-s S    the window those are counted in, and the lockout (default 60)\n"
    "  --trusted-proxy A,...  reverse proxies (IP addresses): their connections are theirs to\n"
    "                         limit, and wrong tokens count against the X-Forwarded-For client\n"
    "  --no-feature-cache     skip the feature lines (adaptive sampling falls back to pattern)\n"
    "  --sample-reuse         streams start each new view from the last view's samples\n"
    "                         (experimental: it does not pay for itself yet, docs/engine.md)\n"
    "  --quiet                no log on stderr\n";

// A comma-separated option in lower case: host names (`origins` false) or origins, each
// "http://" or "https://" and an authority with no path.
std::vector<std::string> comma_list(const CliArgs& args, const std::string& name, bool origins) {
  std::vector<std::string> out;
  const std::string list = args.get_or(name, "");
  for (size_t at = 0; !list.empty();) {
    const size_t comma = std::min(list.find(',', at), list.size());
    std::string item = list.substr(at, comma - at);
    std::transform(item.begin(), item.end(), item.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    const size_t authority = origins ? (item.rfind("http://", 0) == 0 ? 7 : item.rfind("https://", 0) == 0 ? 8 : 0) : 0;
    const bool ok = !item.empty() && (!origins || authority > 0) && item.size() > authority &&
                    item.find_first_of("/ \t", authority) == std::string::npos;
    if (!ok)
      throw UsageError("--" + name + " wants a comma-separated list of " +
                       (origins ? "origins (http[s]://host[:port])" : "host names") + ", got '" + list + "'");
    out.push_back(item);
    if (comma >= list.size()) break;
    at = comma + 1;
  }
  return out;
}

int run(const CliArgs& args) {
  const bool quiet = args.has("quiet");
  const std::string listen = args.get_or("listen", "127.0.0.1:8080");
  const size_t colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0) throw UsageError("--listen wants HOST:PORT, got '" + listen + "'");
  ServerOptions options;
  options.host = listen.substr(0, colon);
  if (options.host.size() > 2 && options.host.front() == '[' && options.host.back() == ']')
    options.host = options.host.substr(1, options.host.size() - 2);
  try {
    size_t used = 0;
    const int port = std::stoi(listen.substr(colon + 1), &used);
    if (used != listen.size() - colon - 1 || port < 0 || port > 65535) throw std::invalid_argument("port");
    options.port = uint16_t(port);
  } catch (const std::exception&) {
    throw UsageError("--listen wants HOST:PORT with a port in 0..65535, got '" + listen + "'");
  }
  options.io_threads = args.get_int("io-threads", 2, 1, 64);
  options.hello_timeout_s = args.get_int("hello-timeout-s", 10, 1, 3600);
  options.max_connections = size_t(args.get_int("max-connections", 256, 1, 65536));
  options.quiet = quiet;
  options.max_upload_bytes = size_t(args.get_int("max-upload-mb", 256, 1, 16384)) << 20;

  std::optional<std::string> token;
  if (auto f = args.get("token-file")) token = load_token_file(*f);
  // Whether the bind is loopback is decided from the address it binds (run_http_server), not
  // from this string: "127.evil.example" is a name, and names resolve anywhere.
  options.public_hosts = comma_list(args, "public-host", false);
  options.allow_origins = comma_list(args, "allow-origin", true);
  options.trusted_proxies = comma_list(args, "trusted-proxy", false);

  keep_frame_buffers_in_heap();
  const int threads = args.get_int("threads", 0, 0, 1024);
  const auto limit = limit_threads(threads);

  EmbreeDevice device;
  SceneRegistry::Options so;
  so.dir = args.get_or("scenes", "");
  so.max_scenes = size_t(args.get_int("max-scenes", 64, 1, 100000));
  so.limits = load_limits_from_args(args);
  so.feature_cache = !args.has("no-feature-cache");
  so.quiet = quiet;
  SceneRegistry scenes(device, so);
  scenes.start();
  RendererOptions ro;
  ro.max_load = args.get_int("max-load", 40, 5, 100) / 100.0;
  ro.sample_reuse = args.has("sample-reuse");
  ro.still_memory_bytes = size_t(args.get_int("still-memory-mb", 2048, 0, 1 << 20)) << 20;
  std::unique_ptr<FrameRenderer> renderer = make_default_renderer(ro);
  Metrics metrics;
  ServiceContext ctx(scenes, *renderer, metrics);
  ctx.token = token;
  ctx.max_sessions = size_t(args.get_int("max-sessions", 16, 1, 4096));
  ClientLimits::Options client_limits;
  client_limits.connections_per_address = size_t(args.get_int("max-connections-per-address", 64, 0, 65536));
  client_limits.token_failures = size_t(args.get_int("token-failures", 10, 1, 1000000));
  client_limits.window_ns = int64_t(args.get_int("token-lockout-s", 60, 1, 86400)) * 1'000'000'000;
  ctx.clients.set_options(client_limits);

  // Admission control's cost model, measured on builtin:default once its lines are built
  // and the start-up loads are done (or a minute has passed), then on every other scene
  // resident by then (their lines cost what they cost); in the background, so the server
  // listens at once (on the default model and its first frames until then).
  std::thread calibration([&] {
    for (int i = 0; i < 600 && !ctx.stopping; ++i) {
      try {
        const auto scene = scenes.get("builtin:default");
        if (scene->features && (scenes.idle() || i >= 599)) {
          const std::string measured = renderer->calibrate(*scene, 640, 480);
          if (!quiet) std::fprintf(stderr, "serve: admission cost model measured on builtin:default %s\n", measured.c_str());
          for (const SceneListing& l : scenes.list()) {
            if (ctx.stopping) return;
            if (l.name == "builtin:default" || l.state != "ready" || l.features != "ready") continue;
            try {
              const std::string measured = renderer->calibrate(*scenes.get(l.name), 640, 480);
              if (!quiet) std::fprintf(stderr, "serve: admission cost measured on %s %s\n", l.name.c_str(), measured.c_str());
            } catch (const std::exception& e) {
              std::fprintf(stderr, "serve: cannot measure the admission cost of %s: %s\n", l.name.c_str(), e.what());
            }
          }
          // Stills at the size they are asked for by default (PROTOCOL.md), so the first one
          // is planned from measured costs; other sizes start from these, scaled.
          for (const SceneListing& l : scenes.list()) {
            if (ctx.stopping) return;
            if (l.state != "ready" || l.features != "ready") continue;
            try {
              const std::string measured = renderer->warm_stills(scenes.get(l.name), 1024, 768);
              if (!quiet) std::fprintf(stderr, "serve: stills of %s measured %s\n", l.name.c_str(), measured.c_str());
            } catch (const std::exception& e) {
              std::fprintf(stderr, "serve: cannot measure the stills of %s: %s\n", l.name.c_str(), e.what());
            }
          }
          return;
        }
      } catch (const std::exception&) {
        // not loaded yet
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  // Stopped and joined on every way out, a listener that cannot bind included (a joinable
  // std::thread destroyed by the unwinding would abort the process).
  struct JoinOnExit {
    ServiceContext& ctx;
    std::thread& thread;
    ~JoinOnExit() {
      ctx.stopping = true;
      if (thread.joinable()) thread.join();
    }
  } join_calibration{ctx, calibration};
  // Returns once every session's thread is gone (frames in flight finish first).
  const int rc = run_http_server(options, ctx);
  ctx.stopping = true;
  calibration.join();
  scenes.stop();
  if (!quiet) std::fprintf(stderr, "serve: stopped\n");
  return rc;
}

}  // namespace

int serve_command(int argc, char** argv) {
  static const std::string usage = std::string(kServeUsage) + kLoadLimitUsage;
  std::set<std::string> options = {"listen", "scenes", "token-file", "public-host",
                                   "allow-origin", "threads", "max-sessions", "max-scenes",
                                   "max-upload-mb", "still-memory-mb", "io-threads", "hello-timeout-s", "max-load",
                                   "max-connections-per-address", "token-failures", "token-lockout-s",
                                   "trusted-proxy", "max-connections"};
  options.insert(kLoadLimitOptions.begin(), kLoadLimitOptions.end());
  return run_subcommand("serve", argc, argv, usage.c_str(), options, {"quiet", "no-feature-cache", "sample-reuse"}, run);
}

}  // namespace hardline
