// hardline-bench deadline: an orbit camera path rendered as streaming frames under a hard
// deadline, by one or several sessions sharing the machine through the EDF scheduler after
// admission control. Every frame is timed from its request to its encoded bytes.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <thread>
#include <utility>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include "bench_common.h"
#include "common/frame_memory.h"
#include "common/threads.h"
#include "features/volume_isosurface.h"
#include "image/encode.h"
#include "scene/load_scene.h"
#include "schedule/frame_scheduler.h"
#include "trace/render_full.h"
#include "trace/volume_render.h"

namespace hardline::bench {

namespace {

struct FrameRecord {
  double frame_ms, overshoot_ms, traced_fraction;
  bool within_1ms;
  double plan_ms, budget_ms, trace_ms, reconstruct_ms, display_ms, encode_ms;
  double depth_ms, lines_ms, visibility_ms, featurebuf_ms, queue_ms, samples_ms;
  double plan_scale;  // the feature-buffer scale the frame's view was planned at
  bool features_skipped;  // planned from coverage alone: the plan ran late, or ...
  bool lines_not_worth;   // ... its lines were not worth their time
  bool coverage_only;     // went without lines from the start: coverage alone, no depth pass
  bool coarse_base;       // its base lattice went out in the coarse look: no time for a quarter of it
  bool queue_completed;   // it wrote the rest of a queue its view planned in part
  size_t pixels_traced;   // traced pixels in the frame's sample set (all of a progressive view's)
  size_t rays_this_frame; // primary rays this frame traced
  size_t reduced_rays;    // of which at reduced quality (the per-ray quality knob)
  size_t abandoned_rays;  // claimed by a stalled helper, dropped at the let-go, queued again
  size_t base_rays;       // its view's base lattice
  double reused_fraction; // pixels shown from earlier views (sample reuse), of the frame's
  double reuse_ms;        // reprojecting them (a part of the plan)
  size_t reuse_points, reuse_occluded;  // the store before this view, and the winners its tests dropped
};

// One frame's record for --per-frame: what a bad run's frames did, one by one.
nlohmann::json frame_json(size_t session, size_t index, const FrameRecord& f) {
  return {{"session", session}, {"frame", index}, {"frame_ms", f.frame_ms}, {"within_1ms", f.within_1ms},
          {"budget_ms", f.budget_ms}, {"plan_ms", f.plan_ms}, {"trace_ms", f.trace_ms},
          {"reconstruct_ms", f.reconstruct_ms}, {"display_ms", f.display_ms}, {"encode_ms", f.encode_ms},
          {"plan_scale", f.plan_scale}, {"traced_fraction", f.traced_fraction}, {"pixels_traced", f.pixels_traced},
          {"rays_this_frame", f.rays_this_frame}, {"features_skipped", f.features_skipped},
          {"lines_not_worth", f.lines_not_worth}, {"coverage_only", f.coverage_only}, {"coarse_base", f.coarse_base}, {"reduced", f.reduced_rays > 0},
          {"reduced_rays", f.reduced_rays}, {"abandoned_rays", f.abandoned_rays}, {"base_rays", f.base_rays},
          {"queue_ms", f.queue_ms}, {"samples_ms", f.samples_ms}, {"depth_ms", f.depth_ms},
          {"reused_fraction", f.reused_fraction}, {"reuse_ms", f.reuse_ms}, {"reuse_points", f.reuse_points},
          {"reuse_occluded", f.reuse_occluded}};
}

nlohmann::json summarize(const std::vector<FrameRecord>& frames, double deadline_ms, SamplingMode mode) {
  std::vector<double> ms, over, frac;
  size_t ok = 0;
  for (const FrameRecord& f : frames) {
    ms.push_back(f.frame_ms);
    over.push_back(f.overshoot_ms);
    frac.push_back(f.traced_fraction);
    ok += f.within_1ms ? 1 : 0;
  }
  double mean = 0.0, lo = frames.empty() ? 0.0 : 1.0;
  for (double v : frac) {
    mean += v;
    lo = std::min(lo, v);
  }
  nlohmann::json j;
  j["frames"] = frames.size();
  j["within_deadline_1ms"] = frames.empty() ? 0.0 : double(ok) / double(frames.size());
  j["frame_ms"] = {{"p50", percentile(ms, 0.5)}, {"p99", percentile(ms, 0.99)}, {"max", percentile(ms, 1.0)}};
  j["overshoot_ms"] = {{"p99", percentile(over, 0.99)}, {"max", percentile(over, 1.0)}};
  j["traced_fraction"] = {{"mean", frames.empty() ? 0.0 : mean / double(frames.size())}, {"min", lo}};
  // The fixed per-frame costs as a share of the deadline (docs/design.md "Measures that matter").
  auto median_of = [&](double FrameRecord::*field) {
    std::vector<double> v;
    for (const FrameRecord& f : frames) v.push_back(f.*field);
    return percentile(v, 0.5);
  };
  j["stage_ms_p50"] = {{"plan", median_of(&FrameRecord::plan_ms)},
                       {"plan.depth", median_of(&FrameRecord::depth_ms)},
                       {"plan.lines", median_of(&FrameRecord::lines_ms)},
                       {"plan.visibility", median_of(&FrameRecord::visibility_ms)},
                       {"plan.featurebuf", median_of(&FrameRecord::featurebuf_ms)},
                       {"plan.queue", median_of(&FrameRecord::queue_ms)},
                       {"plan.samples", median_of(&FrameRecord::samples_ms)},
                       {"plan.reuse", median_of(&FrameRecord::reuse_ms)},
                       {"trace", median_of(&FrameRecord::trace_ms)},
                       {"reconstruct", median_of(&FrameRecord::reconstruct_ms)},
                       {"display", median_of(&FrameRecord::display_ms)},
                       {"encode", median_of(&FrameRecord::encode_ms)}};
  {  // what the post-trace reserve must cover: its spread, not only its median
    std::vector<double> post;
    for (const FrameRecord& f : frames) post.push_back(f.reconstruct_ms + f.display_ms + f.encode_ms);
    j["post_trace_ms"] = {{"p50", percentile(post, 0.5)}, {"p99", percentile(post, 0.99)},
                          {"p999", percentile(post, 0.999)}, {"max", percentile(post, 1.0)}};
  }
  if (mode != SamplingMode::Subsample) {  // its trace cannot stop: a subsampled frame is traced whole
    // How far tracing ran past its stop: the last claims in flight, in frames that reached
    // the stop (not those whose coarse lattice ran to its own later stop on purpose).
    std::vector<double> past;
    for (const FrameRecord& f : frames)
      if (f.trace_ms >= f.budget_ms && f.budget_ms > 0.0 && !f.coarse_base) past.push_back(f.trace_ms - f.budget_ms);
    j["trace_past_stop_ms"] = {{"frames", past.size()}, {"p50", percentile(past, 0.5)}, {"p99", percentile(past, 0.99)}};
  }
  j["reused_fraction_p50"] = median_of(&FrameRecord::reused_fraction);
  j["plan_scale_p50"] = median_of(&FrameRecord::plan_scale);  // what the session chose (featurebuf_scale: asked)
  auto count_of = [&](bool FrameRecord::*flag) {
    return size_t(std::count_if(frames.begin(), frames.end(), [&](const FrameRecord& f) { return f.*flag; }));
  };
  j["features_skipped"] = count_of(&FrameRecord::features_skipped);
  j["lines_not_worth"] = count_of(&FrameRecord::lines_not_worth);
  j["coverage_only"] = count_of(&FrameRecord::coverage_only);
  j["coarse_base"] = count_of(&FrameRecord::coarse_base);
  j["queue_completed"] = count_of(&FrameRecord::queue_completed);
  j["reduced_quality_frames"] =
      size_t(std::count_if(frames.begin(), frames.end(), [](const FrameRecord& f) { return f.reduced_rays > 0; }));
  const double fixed = median_of(&FrameRecord::plan_ms) + median_of(&FrameRecord::reconstruct_ms) +
                       median_of(&FrameRecord::display_ms) + median_of(&FrameRecord::encode_ms);
  j["fixed_share_of_deadline"] = fixed / deadline_ms;
  return j;
}

}  // namespace

int deadline_bench(int argc, char** argv) {
  const CliArgs args = bench_args(argc, argv, {"scene", "width", "height", "deadline-ms", "frames", "sessions", "mode", "save-frames",
                        "threads", "fps", "ao-samples", "save-every", "tf", "admission", "reduced-bucket",
                        "featurebuf-scale", "per-frame", "queue-group", "reuse"});
  const std::string source = args.get_or("scene", "builtin:default");
  const int width = args.get_int("width", 1024), height = args.get_int("height", 768);
  const double deadline_ms = std::stod(args.get_or("deadline-ms", "33.3"));
  const double fps = std::stod(args.get_or("fps", std::to_string(1000.0 / deadline_ms)));
  const int frames = args.get_int("frames", 120), sessions = args.get_int("sessions", 1);
  const SamplingMode mode = parse_sampling_mode(args.get_or("mode", "adaptive"));
  if (mode != SamplingMode::Adaptive && mode != SamplingMode::Subsample && mode != SamplingMode::Pattern)
    throw std::invalid_argument("--mode must be adaptive, pattern or subsample");
  keep_frame_buffers_in_heap();  // as the server does
  const int threads = args.get_int("threads", 0);
  const auto limit = limit_threads(threads);

  EmbreeDevice device;
  std::shared_ptr<const Scene> scene = Scene::build(device, load_scene(source));
  std::shared_ptr<const FeatureCache> cache;
  ShadingSettings shading = shading_preset(ShadingPreset::SciVis);
  if (scene->data().volume)  // volume scenes: --tf PRESET|FILE.json, features from its iso-surfaces
    shading.volume = std::make_shared<const VolumeStyle>(load_transfer_function(args.get_or("tf", kDefaultTransferFunction)));
  if (mode == SamplingMode::Adaptive)
    cache = std::make_shared<FeatureCache>(build_scene_feature_cache(scene->data(), volume_style_of(shading).tf()));
  shading.ao_samples = args.get_int("ao-samples", shading.ao_samples);

  // Calibrate the cost model on this machine with one unhurried frame.
  const CostModel model = measure_cost_model(scene, cache, shading, width, height, mode);
  AdmissionControl admission(model);
  FrameScheduler scheduler;

  SessionDemand demand;
  demand.width = width;
  demand.height = height;
  demand.fps = fps;
  demand.deadline_ms = deadline_ms;
  std::vector<uint64_t> admitted;
  nlohmann::json refusals = nlohmann::json::array();
  // --admission off measures the deadline mechanism alone, sessions the machine cannot serve
  // at the minimum quality included.
  const std::string admission_mode = args.get_or("admission", "on");
  if (admission_mode != "on" && admission_mode != "off") throw std::invalid_argument("--admission must be on or off");
  for (int s = 0; s < sessions; ++s) {
    if (admission_mode == "off") {
      admitted.push_back(uint64_t(s));
      continue;
    }
    const AdmissionDecision d = admission.admit(uint64_t(s), demand);
    if (d.admitted) admitted.push_back(uint64_t(s));
    else refusals.push_back({{"session", s}, {"reason", d.reason}});
  }

  // The per-ray quality knob: buckets from this one on trace at reduced quality (-1: never,
  // 0: the session decides, by how short of time a view is).
  const int reduced_bucket = args.get_int("reduced-bucket", FrameRequest{}.reduced_quality_bucket);
  const int featurebuf_scale = args.get_int("featurebuf-scale", FeatureBufferOptions{}.scale);
  const int queue_group = args.get_int("queue-group", AdaptiveSettings{}.queue_group_px);
  // Sample reuse across views (serve --sample-reuse), off by default as in the server.
  const std::string reuse = args.get_or("reuse", "off");
  if (reuse != "on" && reuse != "off") throw std::invalid_argument("--reuse must be on or off");
  const std::string save_dir = args.get_or("save-frames", "");
  const std::string per_frame_path = args.get_or("per-frame", "");
  if (!per_frame_path.empty()) write_file(per_frame_path, {});  // a path it cannot write fails now, not after the run
  const int save_every = std::max(1, args.get_int("save-every", 10));
  if (!save_dir.empty()) std::filesystem::create_directories(save_dir);
  std::vector<std::vector<FrameRecord>> records(admitted.size());
  // Saved frames wait in memory and are written after the timed run, as the references are
  // rendered then: a PNG encoded between two frames (~20 ms on one core) made the next frame
  // of a 60 fps stream late now and then. Past kHeldBytes they are written at once.
  constexpr size_t kHeldBytes = size_t(512) << 20;
  std::vector<std::vector<std::pair<std::string, ImageRGB8>>> held(admitted.size());
  std::atomic<size_t> held_bytes{0};
  std::vector<std::thread> viewers;
  // Every viewer's session calibrated and warmed up before the clock starts, as the server
  // does at a session's start: cold caches and first page touches are not the stream's.
  std::vector<std::unique_ptr<FrameSession>> sessions_of;
  for (size_t v = 0; v < admitted.size(); ++v) {
    SessionOptions options;  // seeded with the calibration's plan costs, as served sessions are
    options.initial_plan_ns = model.fixed.plan_ns(width, height);
    options.reuse_samples = reuse == "on";
    sessions_of.push_back(std::make_unique<FrameSession>(scene, cache, shading, steady_clock_source(), options));
    FrameSession& s = *sessions_of.back();
    s.calibrate(width, height, ImageFormat::Jpeg);
    FrameRequest warm;
    warm.width = width;
    warm.height = height;
    warm.mode = mode;
    warm.deadline_ms = deadline_ms;  // planned at the scale the stream's frames will be
    warm.settings.featurebuf.scale = featurebuf_scale;
    warm.settings.queue_group_px = queue_group;
    warm.max_rays = size_t(width) * size_t(height) / 100;
    // The first frame's camera, as the server warms a session with its first request's.
    warm.camera = orbit_camera(scene->bounds(), Orbit{float(v) * 90.0f, 20.0f, 2.5f});
    for (int k = 0; k < 2; ++k) {  // two, as the server does (FrameRenderer::prepare)
      warm.arrival_ns = steady_now_ns();
      scheduler.submit_frame(s, warm).get();  // through the scheduler and its trace crew, as served
    }
  }
  const int64_t start = steady_now_ns() + 20 * kNsPerMs;
  for (size_t v = 0; v < admitted.size(); ++v)
    viewers.emplace_back([&, v] {
      FrameSession& session = *sessions_of[v];
      const int64_t period = int64_t(1e9 / fps);
      for (int i = 0; i < frames; ++i) {
        const int64_t at = start + int64_t(i) * period + int64_t(v) * period / int64_t(admitted.size());
        while (steady_now_ns() < at) std::this_thread::sleep_for(std::chrono::microseconds(200));
        FrameRequest req;
        req.width = width;
        req.height = height;
        req.mode = mode;
        req.deadline_ms = deadline_ms;
        req.reduced_quality_bucket = reduced_bucket;
        req.settings.featurebuf.scale = featurebuf_scale;
        req.settings.queue_group_px = queue_group;
        req.settings.alpha = default_priority_map(scene->data().volume != nullptr);
        req.camera = orbit_camera(scene->bounds(), Orbit{float(v) * 90.0f + 360.0f * float(i) / float(frames), 20.0f, 2.5f});
        req.arrival_ns = steady_now_ns();
        RenderedFrame f = scheduler.submit_frame(session, req).get();
        records[v].push_back({f.stats.frame_ms, f.stats.overshoot_ms, f.stats.traced_fraction,
                              f.stats.frame_ms <= deadline_ms + 1.0, f.stats.plan_ms, f.stats.budget_ms, f.stats.trace_ms,
                              f.stats.reconstruct_ms, f.stats.display_ms, f.stats.encode_ms, f.stats.depth_ms,
                              f.stats.lines_ms, f.stats.visibility_ms, f.stats.featurebuf_ms, f.stats.queue_ms,
                              f.stats.samples_ms, double(f.stats.featurebuf_scale), f.stats.features_skipped, f.stats.lines_not_worth,
                              f.stats.coverage_only, f.stats.coarse_base, f.stats.queue_completed,
                              f.stats.pixels_traced, f.stats.rays_this_frame, f.stats.reduced_rays, f.stats.abandoned_rays,
                              f.stats.base_rays,
                              double(f.stats.reused_pixels) / (double(width) * double(height)), f.stats.reuse_ms,
                              f.stats.reuse.kept, f.stats.reuse.occluded});
        if (f.stats.frame_ms > deadline_ms + 1.0)  // say why a frame was late, on stderr
          std::fprintf(stderr,
                       "late: session %zu frame %d: %.2f ms (plan %.2f, budget %.2f, trace %.2f, reconstruct %.2f, "
                       "display %.2f, encode %.2f)\n",
                       v, i, f.stats.frame_ms, f.stats.plan_ms, f.stats.budget_ms, f.stats.trace_ms,
                       f.stats.reconstruct_ms, f.stats.display_ms, f.stats.encode_ms);
        if (!save_dir.empty() && i % save_every == 0) {
          char name[64];
          // The displayed image before the stream's JPEG: quality is the renderer's, not the codec's.
          std::snprintf(name, sizeof name, "/s%zu_f%04d.png", v, i);
          const size_t bytes = f.display.rgb.size();
          if (held_bytes.fetch_add(bytes) + bytes <= kHeldBytes) {
            held[v].emplace_back(save_dir + name, std::move(f.display));  // its last use
          } else {
            held_bytes.fetch_sub(bytes);
            write_file(save_dir + name, encode_png(f.display));
          }
        }
      }
    });
  for (auto& t : viewers) t.join();
  for (const auto& frames_of_viewer : held)
    for (const auto& [path, image] : frames_of_viewer) write_file(path, encode_png(image));

  // References for bench/quality, rendered after the timed run so they disturb nothing.
  std::vector<double> full_ms;  // the full-quality frame time, for comparison (paper Fig. 8)
  if (!save_dir.empty()) {
    DisplayTransform display;
    for (size_t v = 0; v < admitted.size(); ++v)
      for (int i = 0; i < frames; i += save_every) {
        const Camera cam = orbit_camera(scene->bounds(), Orbit{float(v) * 90.0f + 360.0f * float(i) / float(frames), 20.0f, 2.5f});
        ImageRGBf full;
        const int64_t t0 = steady_now_ns();
        render_full(TraceContext(*scene, cam, shading, width, height), full);
        full_ms.push_back(ns_to_ms(steady_now_ns() - t0));
        char name[64];
        std::snprintf(name, sizeof name, "/s%zu_f%04d_full.png", v, i);
        write_image(save_dir + name, display.to_display(full));
      }
  }

  if (!per_frame_path.empty()) {
    nlohmann::json list = nlohmann::json::array();
    for (size_t v = 0; v < records.size(); ++v)
      for (size_t i = 0; i < records[v].size(); ++i) list.push_back(frame_json(v, i, records[v][i]));
    const std::string text = list.dump(1) + "\n";
    write_file(per_frame_path, std::vector<uint8_t>(text.begin(), text.end()));
  }

  std::vector<FrameRecord> all;
  nlohmann::json per_session = nlohmann::json::array();
  for (size_t v = 0; v < records.size(); ++v) {
    per_session.push_back(summarize(records[v], deadline_ms, mode));
    all.insert(all.end(), records[v].begin(), records[v].end());
  }
  nlohmann::json out = summarize(all, deadline_ms, mode);
  out["benchmark"] = "deadline";
  out["scene"] = source;
  out["mode"] = to_string(mode);
  out["width"] = width;
  out["height"] = height;
  out["deadline_ms"] = deadline_ms;
  out["fps"] = fps;
  out["reduced_bucket"] = reduced_bucket;
  out["featurebuf_scale"] = featurebuf_scale;
  out["queue_group"] = queue_group;
  out["threads"] = threads > 0 ? threads : tbb::info::default_concurrency();
  out["sessions_requested"] = sessions;
  out["sessions_admitted"] = admitted.size();
  out["refused"] = refusals;
  out["admission"] = admission_mode;
  nlohmann::json plan_by_scale = nlohmann::json::object();
  for (const auto& [scale, ns] : model.fixed.plan_ns_per_pixel) plan_by_scale[std::to_string(scale)] = ns;
  out["cost_model"] = {{"fixed_ns_per_pixel", model.fixed_ns_per_pixel},
                       {"plan_ns_per_pixel", plan_by_scale},
                       {"post_ns_per_pixel", model.fixed.post_ns_per_pixel},
                       {"session_fixed_ns_per_pixel", model.fixed.ns_per_pixel(width, height, deadline_ms)},
                       {"coarsest_fixed_ns_per_pixel", model.coarsest_fixed_ns_per_pixel},
                       {"ns_per_ray", model.ns_per_ray},
                       {"coarse_ns_per_ray", model.coarse_ns_per_ray},
                       {"base_ray_fraction", model.base_ray_fraction},
                       {"least_frame_ms", model.least_frame_ns(demand) / 1e6}};
  if (!full_ms.empty()) {
    std::sort(full_ms.begin(), full_ms.end());
    out["full_frame_ms"] = {{"p50", full_ms[full_ms.size() / 2]}, {"max", full_ms.back()}};
  }
  out["per_session"] = per_session;
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace hardline::bench
