// `hardline render`: load a scene, trace one full-quality frame, colour-manage, encode.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include "common/stopwatch.h"
#include "cli_args.h"
#include "common/threads.h"
#include "color/display_transform.h"
#include "commands.h"
#include "image/encode.h"
#include "scene/load_scene.h"
#include "scene/scene.h"
#include "features/view_independent.h"
#include "features/volume_isosurface.h"
#include "schedule/adaptive_frame.h"
#include "schedule/frame_session.h"
#include "trace/render_full.h"
#include "trace/volume_render.h"

namespace hardline {

namespace {

const char* kRenderUsage =
    "usage: hardline render [options]\n"
    "\n"
    "  --scene PATH|builtin:NAME   scene to load (default builtin:default)\n"
    "  --width W --height H        frame size in pixels (default 1024x768, at most 16384)\n"
    "  --orbit AZ,EL,DIST          camera orbiting the bounding-box centre: azimuth and\n"
    "                              elevation in degrees, distance in bounding radii\n"
    "                              (default 30,20,2.5)\n"
    "  --camera EX,EY,EZ,TX,TY,TZ,UX,UY,UZ,FOV\n"
    "                              pinhole camera: eye, target, up, vertical fov in degrees\n"
    "  --fov DEG                   vertical field of view for --orbit (default 40)\n"
    "  --out FILE.png|.jpg|.exr    output image (EXR is scene-linear, others sRGB)\n"
    "  --threads N                 worker threads (default: all cores)\n"
    "  --shading scivis|fast|primary\n"
    "                              scivis: shadows, AO, specular, glass (default)\n"
    "                              fast: primary + Lambert + shadow; primary: no shadow\n"
    "  --ao-samples N              ambient-occlusion rays per pixel (default 16)\n"
    "  --bounces N                 glass reflection/refraction depth (default 8)\n"
    "  --spp N                     samples per pixel of a full render: stratified positions\n"
    "                              in each pixel (antialiasing) and N x the AO rays (default 1)\n"
    "  --mode full|adaptive|subsample|pattern\n"
    "                              full: every pixel; adaptive: feature-line priorities on the\n"
    "                              fractal pattern (paper); pattern: the pattern alone;\n"
    "                              subsample: regular subsampling + bilinear (default full)\n"
    "  --rays FRACTION             ray budget as a share of the frame's pixels (default 0.1)\n"
    "  --threshold T               trace rays with p_ray > 0 for a00 = -T instead of a budget\n"
    "  --alpha a00,a10,a01,a11,a20,a02\n"
    "                              the priority map p_ray = sum a_ij p_feat^i p_patt^j\n"
    "                              (default -0.55,0.5,1,0,0,0; volumes -0.825,0.25,1.5,0,0,0)\n"
    "  --features TYPE=P,...       feature priorities in [0,1], 0 switches a type off: contours,\n"
    "                              silhouettes, suggestive, highlights, ridges, valleys\n"
    "                              (default contours=1,silhouettes=1,suggestive=0.5,\n"
    "                              highlights=0.5,ridges=0.6,valleys=0.5)\n"
    "  --feature-faces N           feature-mesh size (default 50000; 0 keeps the mesh)\n"
    "  --featurebuf-scale K        feature buffer at 1/K of the frame per side (default 2)\n"
    "  --seed N                    in-bucket ray order (default 1)\n"
    "  --dump-featurebuf FILE.png  the feature buffer (red background, black primary, grey\n"
    "                              secondary, white homogeneous)\n"
    "  --dump-mask FILE.png        the traced pixels (white), background (red)\n"
    "  --deadline-ms D             render as a streaming frame due D ms after the request:\n"
    "                              adaptive/pattern trace by priority until the budget runs\n"
    "                              out; subsample picks the largest resolution that fits.\n"
    "                              The clock counts the encoding of --out (JPEG or PNG).\n"
    "                              Untimed warm-up frames of nearby views come first, so the\n"
    "                              timed frame is planned from this machine's measured costs\n"
    "  --warmup N                  warm-up frames before a --deadline-ms frame (default 4)\n"
    "  --tf PRESET|FILE.json       volume transfer function: ct-bone (default), ct-skin,\n"
    "                              ct-soft-tissue, or a JSON file (README: volumes)\n"
    "  --volume-step S             volume sample spacing in voxels (default 1)\n"
    "  --jpeg-quality Q            1..100 (default 90)\n"
    "  --stats FILE.json           write frame statistics as JSON ('-' for stdout)\n"
    "  --quiet                     no progress on stderr\n";

struct DeadlineRun {
  const CliArgs& args;
  std::shared_ptr<const Scene> scene;
  std::shared_ptr<const FeatureCache> cache;
  ShadingSettings shading;
  Camera camera;
  AdaptiveSettings adaptive;
  SamplingMode mode;
  ImageFormat format;
  int width, height, jpeg_quality;
};

// One frame as a streaming session renders it: due at arrival + deadline, traced until the
// budget, reconstructed, displayed and encoded (the reserve calibrated first, as a server
// does at start-up).
nlohmann::json render_deadline_frame(const DeadlineRun& r) {
  FrameRequest req;
  req.camera = r.camera;
  req.width = r.width;
  req.height = r.height;
  req.deadline_ms = r.args.get_double("deadline-ms", 33.3, 0.1, 600000.0);
  req.mode = r.mode;
  req.settings = r.adaptive;
  req.encoding = r.format;
  req.jpeg_quality = r.jpeg_quality;
  FrameSession session(r.scene, r.cache, r.shading);
  session.calibrate(r.width, r.height, req.encoding);
  // Untimed frames of views around the asked one (the eye turned about the target) teach the
  // session this machine's plan, trace and post-trace costs, as a server's start-up does:
  // a first frame from nothing plans at the finest scale and writes its whole queue.
  const int warmup = r.args.get_int("warmup", 4, 0, 100);
  nlohmann::json warm = nlohmann::json::array();
  for (int i = 0; i < warmup; ++i) {
    FrameRequest w = req;
    const float angle = glm::radians(10.0f * float(i / 2 + 1) * (i % 2 ? -1.0f : 1.0f));
    const glm::vec3 axis = glm::normalize(r.camera.up);
    w.camera.eye = r.camera.target + glm::vec3(glm::rotate(glm::mat4(1.0f), angle, axis) *
                                               glm::vec4(r.camera.eye - r.camera.target, 0.0f));
    w.arrival_ns = steady_now_ns();
    const FrameStats ws = session.render(w).stats;
    warm.push_back({{"frame_ms", ws.frame_ms}, {"plan_ms", ws.plan_ms}, {"trace_ms", ws.trace_ms},
                    {"traced_fraction", ws.traced_fraction}, {"missed", ws.missed}});
    session.forget_view();
  }
  req.arrival_ns = steady_now_ns();
  const RenderedFrame f = session.render(req);
  write_file(*r.args.get("out"), f.bytes);
  const FrameStats& st = f.stats;
  nlohmann::json j;
  j["width"] = r.width;
  j["height"] = r.height;
  j["mode"] = to_string(r.mode);
  j["shading"] = to_string(r.shading.preset);
  j["deadline_ms"] = st.deadline_ms;
  j["missed"] = st.missed;
  j["overshoot_ms"] = st.overshoot_ms;
  j["buckets_done"] = st.buckets_done;
  j["pixels_traced"] = st.pixels_traced;
  j["traced_fraction"] = st.traced_fraction;
  if (r.mode == SamplingMode::Subsample) j["subsample_scale"] = st.subsample_scale;
  j["rays"] = {{"primary", st.rays.primary}, {"shadow", st.rays.shadow}, {"ao", st.rays.ao},
               {"secondary", st.rays.secondary}, {"total", st.rays.total()}};
  j["time_ms"] = {{"budget", st.budget_ms},       {"plan", st.plan_ms},       {"trace", st.trace_ms},
                  {"reconstruct", st.reconstruct_ms}, {"display", st.display_ms}, {"encode", st.encode_ms},
                  {"frame", st.frame_ms},         {"reserve", ns_to_ms(session.reserve_ns())}};
  j["mrays_per_s"] = st.trace_ms > 0 ? double(st.rays.total()) / (st.trace_ms * 1e3) : 0.0;
  j["warmup"] = {{"frames", warmup}, {"per_frame", warm}};
  j["featurebuf_scale"] = st.featurebuf_scale;
  j["out"] = *r.args.get("out");
  return j;
}

// What `hardline render` was asked for, checked before anything is loaded.
struct RenderJob {
  std::string source, out_path;
  ImageFormat format = ImageFormat::Png;
  int width = 1024, height = 768, threads = 0, used_threads = 1, jpeg_quality = 90, spp = 1;
  ShadingSettings shading;
  SamplingMode mode = SamplingMode::Full;
  LoadOptions load;
  bool quiet = false, deadline = false;
};

RenderJob parse_render_job(const CliArgs& args) {
  RenderJob job;
  job.quiet = args.has("quiet");
  const auto out_path = args.get("out");
  if (!out_path) throw UsageError("--out FILE.png|.jpg|.exr is required");
  job.out_path = *out_path;
  job.format = image_format_from_path(job.out_path);
  job.width = args.get_int("width", 1024, 1, 16384);
  job.height = args.get_int("height", 768, 1, 16384);
  job.threads = args.get_int("threads", 0, 0, 1024);
  if (args.has("orbit") && args.has("camera")) throw UsageError("give either --orbit or --camera, not both");
  job.shading = shading_preset(parse_shading_preset(args.get_or("shading", "scivis")));
  job.shading.ao_samples = args.get_int("ao-samples", job.shading.ao_samples, 0, 1024);
  job.shading.bounces = args.get_int("bounces", job.shading.bounces, 0, 64);
  job.jpeg_quality = args.get_int("jpeg-quality", 90, 1, 100);
  job.load = load_limits_from_args(args);
  job.source = args.get_or("scene", "builtin:default");
  job.mode = parse_sampling_mode(args.get_or("mode", "full"));
  job.spp = args.get_int("spp", 1, 1, 4096);
  job.deadline = args.has("deadline-ms");
  if (job.spp > 1 && (job.mode != SamplingMode::Full || job.deadline))
    throw UsageError("--spp needs --mode full and no --deadline-ms (a converged still)");
  if (job.mode == SamplingMode::Full || job.mode == SamplingMode::Subsample)
    for (const char* opt : {"threshold", "alpha", "features", "dump-featurebuf", "dump-mask"})
      if (args.has(opt)) throw UsageError(std::string("--") + opt + " needs --mode adaptive or pattern");
  if (job.deadline && job.mode == SamplingMode::Full)
    throw UsageError("--deadline-ms needs --mode adaptive, pattern or subsample");
  if (job.deadline && job.format == ImageFormat::Exr)
    throw UsageError("--deadline-ms frames are JPEG or PNG (a frame as streamed)");
  return job;
}

struct LoadedScene {
  std::shared_ptr<const Scene> scene;
  double load_ms = 0.0;
  nlohmann::json load_steps = nlohmann::json::object();
};

// The scene, its BVH, and for a volume its transfer function and step in `job.shading`.
LoadedScene load_render_scene(const CliArgs& args, EmbreeDevice& device, RenderJob& job) {
  LoadedScene out;
  const auto t_load = std::chrono::steady_clock::now();
  SceneData data = load_scene(job.source, job.load, [&](const LoadStep& step) {
    out.load_steps[step.name] = step.ms;
    if (!job.quiet) std::fprintf(stderr, "load %s: %s %.1f ms\n", job.source.c_str(), step.name.c_str(), step.ms);
  });
  out.load_ms = ms_since(t_load);
  out.scene = Scene::build(device, std::move(data));
  if (!job.quiet)
    std::fprintf(stderr, "bvh: %zu triangles in %.1f ms\n", out.scene->triangle_count(), out.scene->bvh_build_ms());
  if (args.has("tf") || args.has("volume-step") || out.scene->data().volume) {
    VolumeStyleOptions vo;
    vo.step = float(args.get_double("volume-step", 1.0, 1e-3, 64.0));
    job.shading.volume =
        std::make_shared<const VolumeStyle>(load_transfer_function(args.get_or("tf", kDefaultTransferFunction)), vo);
  }
  return out;
}

AdaptiveSettings adaptive_settings_from_args(const CliArgs& args, SamplingMode mode, bool volume) {
  AdaptiveSettings adaptive;
  adaptive.mode = mode;
  adaptive.ray_fraction = float(args.get_double("rays", 0.1, 1e-6, 1.0));
  if (args.has("threshold")) adaptive.threshold = float(args.get_double("threshold", 0.3, -100.0, 100.0));
  adaptive.alpha = default_priority_map(volume);
  if (auto a = args.get("alpha")) adaptive.alpha = parse_alpha(*a);
  if (auto f = args.get("features")) adaptive.features = parse_feature_priorities(*f);
  adaptive.featurebuf.scale = args.get_int("featurebuf-scale", 2, 1, 16);
  adaptive.seed = uint32_t(args.get_int("seed", 1, 0, 1 << 30));
  return adaptive;
}

// The view-independent lines, once per scene (the server keeps them resident); none but for
// the adaptive mode.
std::shared_ptr<FeatureCache> build_render_cache(const CliArgs& args, const RenderJob& job, const Scene& scene,
                                                 double& ms) {
  if (job.mode != SamplingMode::Adaptive) return nullptr;
  const auto t_cache = std::chrono::steady_clock::now();
  FeatureCacheOptions cache_options;
  cache_options.prep.target_faces = size_t(args.get_int("feature-faces", int(kDefaultFeatureFaces), 0, 100'000'000));
  // Volumes: iso-surfaces at the histogram peaks the transfer function shows.
  auto cache = std::make_shared<FeatureCache>(
      build_scene_feature_cache(scene.data(), volume_style_of(job.shading).tf(), cache_options));
  ms = ms_since(t_cache);
  if (!job.quiet)
    std::fprintf(stderr, "features: %zu -> %zu faces, curvature and ridges in %.1f ms\n", cache->source_faces,
                 cache->mesh.faces.size(), ms);
  return cache;
}

// One frame without a deadline: full (or accumulated to --spp), adaptive at a ray budget, or
// subsampled; colour-managed, encoded and written. Returns its stats.
nlohmann::json render_untimed_frame(const CliArgs& args, const RenderJob& job, const Scene& scene,
                                    const FeatureCache* cache, const Camera& camera, const AdaptiveSettings& adaptive) {
  const TraceContext ctx(scene, camera, job.shading, job.width, job.height);
  const auto t_trace = std::chrono::steady_clock::now();
  AdaptiveFrame result;
  if (job.spp > 1) {
    const auto t0 = std::chrono::steady_clock::now();
    result.rays = render_accumulated(ctx, job.spp, result.image);
    result.trace_ms = ms_since(t0);
    result.pixels_traced = size_t(job.width) * size_t(job.height);
  } else {
    result = render_adaptive(ctx, camera, cache, adaptive);
  }
  const double pipeline_ms = ms_since(t_trace);
  if (auto path = args.get("dump-featurebuf")) write_image(*path, feature_buffer_image(result.featurebuf));
  if (auto path = args.get("dump-mask")) write_image(*path, traced_mask_image(result.samples));
  double display_ms = 0.0, encode_ms = 0.0;
  if (job.format == ImageFormat::Exr) {
    const auto t_encode = std::chrono::steady_clock::now();
    write_exr(job.out_path, result.image);
    encode_ms = ms_since(t_encode);
  } else {
    const DisplayTransform display;
    const auto t_display = std::chrono::steady_clock::now();
    const ImageRGB8 shown = display.to_display(result.image);
    display_ms = ms_since(t_display);
    const auto t_encode = std::chrono::steady_clock::now();
    const std::vector<uint8_t> bytes =
        job.format == ImageFormat::Jpeg ? encode_jpeg(shown, job.jpeg_quality) : encode_png(shown);
    encode_ms = ms_since(t_encode);
    write_file(job.out_path, bytes);
  }
  const RayCounters& rays = result.rays;
  nlohmann::json stats;
  stats["width"] = job.width;
  stats["height"] = job.height;
  stats["mode"] = to_string(job.mode);
  stats["pixels_traced"] = result.pixels_traced;
  stats["traced_fraction"] = double(result.pixels_traced) / (double(job.width) * double(job.height));
  if (job.mode == SamplingMode::Adaptive) {
    stats["feature_faces"] = cache->mesh.faces.size();
    stats["visible_segments"] = result.visible_segments;
  }
  stats["shading"] = to_string(job.shading.preset);
  stats["ao_samples"] = job.shading.ao_samples;
  stats["spp"] = job.spp;
  stats["bounces"] = job.shading.bounces;
  stats["rays"] = {{"primary", rays.primary},
                   {"shadow", rays.shadow},
                   {"ao", rays.ao},
                   {"secondary", rays.secondary},
                   {"total", rays.total()}};
  stats["time_ms"] = {{"features", result.features_ms},
                      {"featurebuf", result.featurebuf_ms},
                      {"queue", result.queue_ms},
                      {"trace", result.trace_ms},
                      {"reconstruct", result.reconstruct_ms},
                      {"display", display_ms},
                      {"encode", encode_ms},
                      {"frame", pipeline_ms + display_ms + encode_ms}};
  stats["mrays_per_s"] = result.trace_ms > 0.0 ? double(rays.total()) / (result.trace_ms * 1e3) : 0.0;
  stats["out"] = job.out_path;
  return stats;
}

void report_frame(const RenderJob& job, const nlohmann::json& stats) {
  if (job.quiet) return;
  if (job.deadline)
    std::fprintf(stderr, "deadline frame: %.2f ms of %.2f ms, %.1f%% of pixels traced%s, wrote %s\n",
                 stats["time_ms"]["frame"].get<double>(), stats["deadline_ms"].get<double>(),
                 100.0 * stats["traced_fraction"].get<double>(), stats["missed"].get<bool>() ? " (MISSED)" : "",
                 job.out_path.c_str());
  else
    std::fprintf(stderr, "frame: %dx%d, %llu rays in %.1f ms (%.1f Mrays/s), wrote %s\n", job.width, job.height,
                 (unsigned long long)stats["rays"]["total"].get<uint64_t>(), stats["time_ms"]["trace"].get<double>(),
                 stats["mrays_per_s"].get<double>(), job.out_path.c_str());
}

int run(const CliArgs& args) {
  RenderJob job = parse_render_job(args);
  // The thread limit applies to everything below: BVH build, tracing, display transform.
  const auto limit = limit_threads(job.threads);
  job.used_threads = job.threads > 0 ? job.threads : tbb::info::default_concurrency();
  EmbreeDevice device;
  const LoadedScene loaded = load_render_scene(args, device, job);
  const Scene& scene = *loaded.scene;
  const Camera camera = camera_from_args(args, scene.bounds());
  const AdaptiveSettings adaptive = adaptive_settings_from_args(args, job.mode, scene.data().volume != nullptr);
  double feature_cache_ms = 0.0;
  const std::shared_ptr<FeatureCache> cache = build_render_cache(args, job, scene, feature_cache_ms);
  nlohmann::json stats =
      job.deadline ? render_deadline_frame(DeadlineRun{args, loaded.scene, cache, job.shading, camera, adaptive,
                                                       job.mode, job.format, job.width, job.height, job.jpeg_quality})
                   : render_untimed_frame(args, job, scene, cache.get(), camera, adaptive);
  stats["scene"] = job.source;
  stats["triangles"] = scene.triangle_count();
  stats["threads"] = job.used_threads;
  stats["time_ms"]["load"] = loaded.load_ms;
  if (!job.deadline) stats["time_ms"]["load_steps"] = loaded.load_steps;
  stats["time_ms"]["bvh"] = scene.bvh_build_ms();
  stats["time_ms"]["feature_cache"] = feature_cache_ms;
  write_stats(args, stats);
  report_frame(job, stats);
  return 0;
}

}  // namespace

int render_command(int argc, char** argv) {
  static const std::string usage = std::string(kRenderUsage) + kLoadLimitUsage;
  std::set<std::string> options = {"scene", "width", "height", "orbit", "camera", "fov", "out", "threads",
                                   "shading", "ao-samples", "bounces", "jpeg-quality", "stats", "mode", "rays",
                                   "threshold", "alpha", "features", "feature-faces", "featurebuf-scale", "seed",
                                   "dump-featurebuf", "dump-mask", "deadline-ms", "warmup", "tf", "volume-step", "spp"};
  options.insert(kLoadLimitOptions.begin(), kLoadLimitOptions.end());
  return run_subcommand("render", argc, argv, usage.c_str(), options, {"quiet"}, run);
}

}  // namespace hardline
