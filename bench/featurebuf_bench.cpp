// hardline-bench featurebuf: the per-frame feature-buffer path of an adaptive frame
// (kernels/schedule/adaptive_frame.cpp) over an orbit of views, each stage timed apart:
// the coverage depth buffer at frame / scale, the view-dependent lines (+ the cached
// ridges and valleys), their visibility against that depth buffer, and the feature buffer
// itself (build_feature_buffer; the ray queue and the samples read it at its own scale).
// The feature cache is built once, untimed. `checksum` hashes every buffer's contents, so
// two builds can be compared for identical output.
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include "bench_common.h"
#include "common/threads.h"
#include "featurebuf/feature_buffer.h"
#include "features/view_independent.h"
#include "features/visibility.h"
#include "scene/load_scene.h"
#include "scene/scene.h"

namespace hardline::bench {

namespace {

uint64_t fnv1a(uint64_t h, const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

nlohmann::json stat(const std::vector<double>& v) {
  return {{"median", percentile(v, 0.5)}, {"p99", percentile(v, 0.99)}};
}

}  // namespace

int featurebuf_bench(int argc, char** argv) {
  const CliArgs args = bench_args(argc, argv, {"scene", "width", "height", "threads", "views", "feature-faces", "elevation", "distance",
                        "scale"});
  const std::string source = args.get_or("scene", "builtin:default");
  const int width = args.get_int("width", 1024), height = args.get_int("height", 768);
  const int threads = args.get_int("threads", 0);
  const int views = std::max(30, args.get_int("views", 60));
  const auto limit = limit_threads(threads);

  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene(source));
  FeatureCacheOptions cache_options;
  cache_options.prep.target_faces = size_t(args.get_int("feature-faces", int(kDefaultFeatureFaces)));
  const FeatureCache cache = build_feature_cache(scene->data(), cache_options);

  FeatureBufferOptions fb_options;
  fb_options.scale = args.get_int("scale", fb_options.scale);
  if (fb_options.scale < 1) throw std::invalid_argument("--scale must be >= 1");
  const FeaturePriorities priorities;
  const FeatureTypeMask types = priorities.enabled();
  const int bw = (width + fb_options.scale - 1) / fb_options.scale;
  const int bh = (height + fb_options.scale - 1) / fb_options.scale;
  const float elevation = float(std::stod(args.get_or("elevation", "20")));
  const float distance = float(std::stod(args.get_or("distance", "2.5")));

  std::vector<double> t_depth, t_lines, t_vis, t_fb, t_total, n_visible;
  uint64_t checksum = 1469598103934665603ull;
  ViewScratch scratch;
  FeatureLines lines;
  for (int pass = 0; pass < 2; ++pass)  // pass 0 warms caches and the TBB pool, untimed
    for (int v = 0; v < views; ++v) {
      const Camera camera =
          orbit_camera(scene->bounds(), Orbit{360.0f * float(v) / float(views), elevation, distance});
      const auto t0 = std::chrono::steady_clock::now();
      const DepthBuffer depth = cast_depth_buffer(*scene, camera, bw, bh);
      const auto t1 = std::chrono::steady_clock::now();
      lines.clear();
      view_lines(cache, camera.eye, types, scratch, lines);
      const auto t2 = std::chrono::steady_clock::now();
      const FeatureLines visible = visible_lines(depth, camera, lines, types, scene->bounds().radius());
      const auto t3 = std::chrono::steady_clock::now();
      const FeatureBuffer fb = build_feature_buffer(depth, camera, visible, priorities, width, height, fb_options);
      const auto t4 = std::chrono::steady_clock::now();
      if (pass == 0) continue;
      auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
      t_depth.push_back(ms(t0, t1));
      t_lines.push_back(ms(t1, t2));
      t_vis.push_back(ms(t2, t3));
      t_fb.push_back(ms(t3, t4));
      t_total.push_back(ms(t0, t4));
      n_visible.push_back(double(visible.segments.size()));
      checksum = fnv1a(checksum, fb.p_feat.data(), fb.p_feat.size() * sizeof(float));
      checksum = fnv1a(checksum, fb.primary.data(), fb.primary.size());
    }

  nlohmann::json out;
  out["benchmark"] = "featurebuf";
  out["scene"] = source;
  out["width"] = width;
  out["height"] = height;
  out["buffer_width"] = bw;
  out["buffer_height"] = bh;
  out["scale"] = fb_options.scale;
  out["threads"] = threads > 0 ? threads : tbb::info::default_concurrency();
  out["feature_faces"] = cache.mesh.face_count();
  out["views"] = views;
  out["visibility"] = "depth";
  out["depth_buffer_ms"] = stat(t_depth);
  out["view_lines_ms"] = stat(t_lines);
  out["visibility_ms"] = stat(t_vis);
  out["feature_buffer_ms"] = stat(t_fb);
  out["total_ms"] = stat(t_total);
  out["visible_segments_median"] = percentile(n_visible, 0.5);
  out["checksum"] = hex64(checksum);
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace hardline::bench
