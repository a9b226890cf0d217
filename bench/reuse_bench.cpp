// hardline-bench reuse: the cost of sample reuse across camera motion (reuse/reproject.h) on
// its own. A first view traces every `--stride`th pixel with its surfaces; then each view of
// an orbit --step-deg further keeps the last view's samples, resets its own and reprojects,
// tracing nothing: the store only loses points. Per view: the time to keep and to reproject,
// and how many points each stage saw.
#include <chrono>
#include <cstdio>

#include <nlohmann/json.hpp>
#include <tbb/info.h>

#include "bench_common.h"
#include "common/threads.h"
#include "features/visibility.h"
#include "reuse/reproject.h"
#include "scene/load_scene.h"
#include "trace/trace_pixels.h"

namespace hardline::bench {

int reuse_bench(int argc, char** argv) {
  const CliArgs args = bench_args(argc, argv, {"scene", "width", "height", "threads", "views", "stride", "step-deg", "scale"});
  const int width = args.get_int("width", 1024), height = args.get_int("height", 768);
  const int threads = args.get_int("threads", 0), views = std::max(2, args.get_int("views", 20));
  const int stride = std::max(1, args.get_int("stride", 3)), scale = std::max(1, args.get_int("scale", 2));
  const float step = std::stof(args.get_or("step-deg", "1.5"));
  const auto limit = limit_threads(threads);
  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene(args.get_or("scene", "builtin:default")));
  ShadingSettings look = shading_preset(ShadingPreset::SciVis);
  look.ao_samples = 2;  // the surfaces' values do not matter here, their number does
  std::vector<uint32_t> pixels;
  for (uint32_t p = 0; p < uint32_t(width * height); p += uint32_t(stride)) pixels.push_back(p);
  SampleSet samples(width, height);
  samples.keep_surfaces();
  const Camera first = orbit_camera(scene->bounds(), Orbit{0.0f, 20.0f, 2.5f});
  trace_pixels(TraceContext(*scene, first, look, width, height), pixels.data(), pixels.size(), samples);
  SampleReuse reuse;
  std::vector<double> keep_ms, reproject_ms;
  nlohmann::json per_view = nlohmann::json::array();
  for (int v = 1; v < views; ++v) {
    const Camera cam = orbit_camera(scene->bounds(), Orbit{float(v) * step, 20.0f, 2.5f});
    const TraceContext ctx(*scene, cam, look, width, height);
    const DepthBuffer coverage = cast_depth_buffer(*scene, cam, width / scale, height / scale);
    auto t0 = std::chrono::steady_clock::now();
    reuse.keep_last_view(samples);
    keep_ms.push_back(ms_since(t0));
    std::fill(samples.state.begin(), samples.state.end(), SampleState::Missing);
    t0 = std::chrono::steady_clock::now();
    const ReuseStats st = reuse.reproject(ctx, coverage, scale, samples);
    reproject_ms.push_back(ms_since(t0));
    per_view.push_back({{"kept", st.kept}, {"landed", st.landed}, {"reused", st.reused}, {"occluded", st.occluded},
                        {"stored", st.stored}, {"keep_ms", keep_ms.back()}, {"reproject_ms", reproject_ms.back()}});
  }
  nlohmann::json j;
  j["benchmark"] = "reuse";
  j["scene"] = args.get_or("scene", "builtin:default");
  j["width"] = width;
  j["height"] = height;
  j["threads"] = threads > 0 ? threads : tbb::info::default_concurrency();
  j["first_view_samples"] = pixels.size();
  j["keep_ms"] = {{"median", percentile(keep_ms, 0.5)}, {"max", percentile(keep_ms, 1.0)}};
  j["reproject_ms"] = {{"median", percentile(reproject_ms, 0.5)}, {"max", percentile(reproject_ms, 1.0)}};
  j["store_bytes"] = reuse.bytes();
  j["views"] = per_view;
  std::printf("%s\n", j.dump(2).c_str());
  return 0;
}

}  // namespace hardline::bench
