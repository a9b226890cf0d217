// hardline-bench lines: the feature-line pipeline on one mesh. One-time: curvature, its
// derivative, ridges and valleys on the feature mesh (its preparation timed apart). Per
// frame, over an orbit of views: contours + suggestive contours + highlights + visibility
// (with silhouettes), the work the server repeats for every frame.
// --visibility depth (the default) is the adaptive frame's path: visibility against the
// depth buffer cast once per frame at the feature buffer's resolution (frame / --scale),
// which the feature buffer shares; that cast is reported apart, not in per_frame_ms.
// --visibility rays casts rays at the line samples of a full-size frame instead.
// --types view (the default) times the view-dependent types; --types all adds the cached
// ridges and valleys (copied and visibility-tested per frame, as an adaptive frame does).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include "bench_common.h"
#include "common/threads.h"
#include "features/feature_lines.h"
#include "features/view_independent.h"
#include "features/visibility.h"
#include "scene/load_scene.h"
#include "scene/scene.h"

namespace hardline::bench {

int lines_bench(int argc, char** argv) {
  const CliArgs args = bench_args(argc, argv, {"scene", "width", "height", "threads", "views", "feature-faces", "elevation", "distance",
                        "visibility", "scale", "types"});
  const std::string source = args.get_or("scene", "builtin:default");
  const int width = args.get_int("width", 1024), height = args.get_int("height", 768);
  const int threads = args.get_int("threads", 0);
  const int views = std::max(60, args.get_int("views", 60));
  const std::string vis_mode = args.get_or("visibility", "depth");
  const int scale = args.get_int("scale", 2);
  if (scale < 1) throw std::invalid_argument("--scale must be >= 1");
  const std::string types_name = args.get_or("types", "view");
  if (types_name != "view" && types_name != "all") throw std::invalid_argument("--types must be view or all");
  if (vis_mode != "rays" && vis_mode != "depth") throw std::invalid_argument("--visibility must be rays or depth");
  const auto limit = limit_threads(threads);

  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene(source));
  FeatureCacheOptions options;
  options.prep.target_faces = size_t(args.get_int("feature-faces", int(kDefaultFeatureFaces)));
  const FeatureCache cache = build_feature_cache(scene->data(), options);

  const FeatureTypeMask per_frame_types = types_name == "all" ? kAllFeatureTypes : kViewDependentTypes;
  const int bw = (width + scale - 1) / scale, bh = (height + scale - 1) / scale;
  ViewScratch scratch;
  FeatureLines lines;
  std::vector<double> t_frame, t_lines, t_vis, t_depth;
  std::vector<double> n_segments, n_visible;
  uint64_t checksum = 1469598103934665603ull;
  auto fnv1a = [](uint64_t h, const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
    return h;
  };
  const float elevation = float(std::stod(args.get_or("elevation", "20")));
  const float distance = float(std::stod(args.get_or("distance", "2.5")));
  for (int pass = 0; pass < 2; ++pass)  // pass 0 warms caches and the TBB pool, untimed
    for (int v = 0; v < views; ++v) {
      const Camera camera =
          orbit_camera(scene->bounds(), Orbit{360.0f * float(v) / float(views), elevation, distance});
      // The depth buffer is cast first and timed apart (the feature buffer shares it).
      const auto td = std::chrono::steady_clock::now();
      DepthBuffer depth;
      if (vis_mode == "depth") depth = cast_depth_buffer(*scene, camera, bw, bh);
      const double depth_ms = ms_since(td);
      const auto t0 = std::chrono::steady_clock::now();
      lines.clear();
      view_lines(cache, camera.eye, per_frame_types, scratch, lines);
      const auto t1 = std::chrono::steady_clock::now();
      const FeatureLines visible =
          vis_mode == "rays" ? visible_lines(*scene, camera, width, height, lines, per_frame_types)
                             : visible_lines(depth, camera, lines, per_frame_types, scene->bounds().radius());
      const double total = ms_since(t0);
      if (pass == 0) continue;
      t_frame.push_back(total);
      t_lines.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      t_vis.push_back(total - t_lines.back());
      if (vis_mode == "depth") t_depth.push_back(depth_ms);
      n_segments.push_back(double(lines.segments.size()));
      n_visible.push_back(double(visible.segments.size()));
      for (const LineSegment& seg : visible.segments) {  // FNV-1a over the pieces: identical output, identical hash
        checksum = fnv1a(checksum, &seg.a, sizeof(seg.a));
        checksum = fnv1a(checksum, &seg.b, sizeof(seg.b));
        checksum = fnv1a(checksum, &seg.strength_a, sizeof(float));
        checksum = fnv1a(checksum, &seg.strength_b, sizeof(float));
        checksum = fnv1a(checksum, &seg.type, sizeof(seg.type));
      }
    }

  nlohmann::json out;
  out["benchmark"] = "lines";
  out["scene"] = source;
  out["width"] = width;
  out["height"] = height;
  out["threads"] = threads > 0 ? threads : tbb::info::default_concurrency();
  out["faces"] = cache.source_faces;
  out["feature_faces"] = cache.mesh.face_count();
  out["prep_ms"] = cache.prep_ms;
  out["one_time_ms"] = cache.curvature_ms + cache.ridges_ms;
  out["one_time_breakdown_ms"] = {{"curvature_and_dcurv", cache.curvature_ms}, {"ridges_valleys", cache.ridges_ms}};
  out["ridge_valley_segments"] = cache.ridges_valleys.segments.size();
  out["views"] = views;
  out["visibility"] = vis_mode;
  out["visibility_note"] = vis_mode == "depth"
                               ? "per_frame_ms = view lines + visible_lines against a depth buffer at frame / scale "
                                 "(the adaptive frame's path); the depth-buffer cast, shared with the feature buffer, "
                                 "is depth_buffer_ms"
                               : "per_frame_ms = view lines + visible_lines with rays cast at the line samples";
  out["types"] = types_name;
  if (vis_mode == "depth") {
    out["scale"] = scale;
    out["depth_buffer_size"] = {bw, bh};
    out["depth_buffer_ms"] = {{"median", percentile(t_depth, 0.5)}, {"p99", percentile(t_depth, 0.99)}};
  }
  out["per_frame_ms"] = {{"median", percentile(t_frame, 0.5)}, {"p99", percentile(t_frame, 0.99)}};
  out["per_frame_breakdown_ms"] = {{"lines_median", percentile(t_lines, 0.5)},
                                   {"visibility_median", percentile(t_vis, 0.5)}};
  out["segments_median"] = percentile(n_segments, 0.5);
  out["visible_pieces_median"] = percentile(n_visible, 0.5);
  out["checksum"] = hex64(checksum);
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace hardline::bench
