// `hardline lines`: load a scene, compute its feature lines for one view, keep the visible
// pieces, and draw them one colour per type, as SVG or over a light shading as PNG.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include "common/stopwatch.h"
#include "cli_args.h"
#include "common/threads.h"
#include "color/display_transform.h"
#include "commands.h"
#include "features/line_drawing.h"
#include "features/view_independent.h"
#include "features/volume_isosurface.h"
#include "features/visibility.h"
#include "image/encode.h"
#include "scene/load_scene.h"
#include "scene/scene.h"
#include "trace/render_full.h"
#include "trace/volume_render.h"

namespace hardline {

namespace {

const char* kLinesUsage =
    "usage: hardline lines --scene PATH --out FILE.svg|.png [options]\n"
    "\n"
    "  --scene PATH|builtin:NAME   scene to load (default builtin:default)\n"
    "  --width W --height H        frame size in pixels (default 1024x768)\n"
    "  --orbit AZ,EL,DIST          camera orbiting the bounding-box centre (default 30,20,2.5)\n"
    "  --camera EX,EY,EZ,TX,TY,TZ,UX,UY,UZ,FOV\n"
    "                              pinhole camera: eye, target, up, vertical fov in degrees\n"
    "  --fov DEG                   vertical field of view for --orbit (default 40)\n"
    "  --out FILE.svg|.png         SVG: the lines on white; PNG: over a light shading\n"
    "  --types LIST                comma-separated: contours,silhouettes,suggestive,highlights,\n"
    "                              ridges,valleys or all (default all)\n"
    "  --feature-faces N           meshes with more faces get a smoothed, decimated feature\n"
    "                              mesh of N faces (default 50000; 0 keeps the mesh as it is)\n"
    "  --line-width X              scale the stroke widths (default 1)\n"
    "  --visibility rays|depth     depth-test samples with rays (default) or a depth buffer\n"
    "  --tf PRESET|FILE.json       volume scenes: the transfer function (default ct-bone)\n"
    "  --threads N                 worker threads (default: all cores)\n"
    "  --stats FILE.json           write counts and timings as JSON ('-' for stdout)\n"
    "  --quiet                     no progress on stderr\n";

bool ends_with_ci(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  for (size_t i = 0; i < suffix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) != suffix[i]) return false;
  return true;
}

int run(const CliArgs& args) {
  const bool quiet = args.has("quiet");
  const auto out_path = args.get("out");
  if (!out_path) throw UsageError("--out FILE.svg|.png is required");
  const bool svg = ends_with_ci(*out_path, ".svg");
  if (!svg && !ends_with_ci(*out_path, ".png"))
    throw UsageError("--out must end in .svg or .png, got '" + *out_path + "'");
  const int width = args.get_int("width", 1024, 1, 16384);
  const int height = args.get_int("height", 768, 1, 16384);
  const int threads = args.get_int("threads", 0, 0, 1024);
  if (args.has("orbit") && args.has("camera")) throw UsageError("give either --orbit or --camera, not both");
  FeatureTypeMask types = 0;
  try {
    types = parse_feature_types(args.get_or("types", "all"));
  } catch (const FeatureError& e) {
    throw UsageError(std::string("--types: ") + e.what());
  }
  FeatureCacheOptions cache_options;
  cache_options.prep.target_faces = size_t(args.get_double("feature-faces", double(kDefaultFeatureFaces), 0, 1e9));
  if (cache_options.prep.target_faces > 0 && cache_options.prep.target_faces < 100)
    throw UsageError("--feature-faces must be 0 (keep the mesh) or at least 100");
  const float line_width = float(args.get_double("line-width", 1.0, 0.1, 20.0));
  const std::string vis_mode = args.get_or("visibility", "rays");
  if (vis_mode != "rays" && vis_mode != "depth") throw UsageError("--visibility must be 'rays' or 'depth'");

  const auto limit = limit_threads(threads);
  const int used_threads = threads > 0 ? threads : tbb::info::default_concurrency();

  const std::string source = args.get_or("scene", "builtin:default");
  EmbreeDevice device;
  auto t_load = std::chrono::steady_clock::now();
  SceneData data = load_scene(source);
  const double load_ms = ms_since(t_load);
  auto scene = Scene::build(device, data);
  // Volume scenes: iso-surfaces at the histogram peaks the transfer function shows.
  ShadingSettings shading = shading_preset(ShadingPreset::Fast);
  if (scene->data().volume)
    shading.volume =
        std::make_shared<const VolumeStyle>(load_transfer_function(args.get_or("tf", kDefaultTransferFunction)));
  cache_options.coarse_faces = 0;  // the drawing is of the feature mesh itself; no plan reads a coarse level
  const FeatureCache cache = build_scene_feature_cache(scene->data(), volume_style_of(shading).tf(), cache_options);
  const Scene& hiding = cache.depth_scene ? *cache.depth_scene : *scene;  // what hides lines
  if (!quiet)
    std::fprintf(stderr,
                 "lines: %zu faces -> feature mesh %zu faces (prep %.0f ms), curvature %.0f ms, ridges/valleys %.0f "
                 "ms\n",
                 cache.source_faces, cache.mesh.face_count(), cache.prep_ms, cache.curvature_ms, cache.ridges_ms);

  const Camera camera = camera_from_args(args, scene->bounds());

  auto t_frame = std::chrono::steady_clock::now();
  ViewScratch scratch;
  FeatureLines all;
  view_lines(cache, camera.eye, types, scratch, all);
  const double lines_ms = ms_since(t_frame);
  auto t_vis = std::chrono::steady_clock::now();
  const FeatureLines visible =
      vis_mode == "rays" ? visible_lines(hiding, camera, width, height, all, types)
                         : visible_lines(cast_depth_buffer(hiding, camera, width, height), camera, all, types,
                                         scene->bounds().radius());
  const double vis_ms = ms_since(t_vis);

  const ScreenProjection proj(camera, width, height);
  auto t_draw = std::chrono::steady_clock::now();
  if (svg) {
    std::ofstream f(*out_path, std::ios::binary);
    if (!f) throw std::runtime_error("cannot write " + *out_path);
    f << lines_svg(proj, visible, types, line_width);
    if (!f) throw std::runtime_error("error writing " + *out_path);
  } else {
    // A light shading under the lines: the fast preset, pulled two thirds of the way to white.
    const TraceContext ctx(*scene, camera, shading, width, height);
    ImageRGBf shaded;
    render_full(ctx, shaded);
    ImageRGB8 img = DisplayTransform().to_display(shaded);
    for (uint8_t& c : img.rgb) c = uint8_t(255 - (255 - int(c)) / 3);
    draw_lines(img, proj, visible, types, line_width);
    write_file(*out_path, encode_png(img));
  }
  const double draw_ms = ms_since(t_draw);

  nlohmann::json stats;
  stats["scene"] = source;
  stats["width"] = width;
  stats["height"] = height;
  stats["threads"] = used_threads;
  stats["faces"] = cache.source_faces;
  stats["feature_faces"] = cache.mesh.face_count();
  stats["feature_size"] = cache.curvature.feature_size;
  nlohmann::json counts = nlohmann::json::object();
  for (int t = 0; t < kFeatureTypeCount; ++t) {
    if (!(types & (1u << unsigned(t)))) continue;
    counts[to_string(FeatureType(t))] = {{"segments", all.count[size_t(t)]},
                                         {"visible_pieces", visible.count[size_t(t)]}};
  }
  stats["lines"] = counts;
  stats["time_ms"] = {{"load", load_ms},           {"bvh", scene->bvh_build_ms()}, {"prep", cache.prep_ms},
                      {"curvature", cache.curvature_ms}, {"ridges_valleys", cache.ridges_ms},
                      {"view_lines", lines_ms},    {"visibility", vis_ms},         {"draw", draw_ms}};
  stats["visibility"] = vis_mode;
  stats["out"] = *out_path;
  write_stats(args, stats);
  if (!quiet)
    std::fprintf(stderr, "lines: %zu segments, %zu visible pieces; view %.2f ms, visibility %.2f ms; wrote %s\n",
                 all.segments.size(), visible.segments.size(), lines_ms, vis_ms, out_path->c_str());
  return 0;
}

}  // namespace

int lines_command(int argc, char** argv) {
  return run_subcommand("lines", argc, argv, kLinesUsage,
                       {"scene", "width", "height", "orbit", "camera", "fov", "out", "types", "feature-faces",
                        "line-width", "visibility", "threads", "stats", "tf"},
                       {"quiet"}, run);
}

}  // namespace hardline
