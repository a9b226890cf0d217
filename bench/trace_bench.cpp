// hardline-bench trace: hardline's tracer (primary + Lambert preset) against two bare
// Embree loops written here with the same camera and shading: rtcIntersect1 per pixel,
// coherent rtcIntersect16 over 4x4 blocks, and coherent rtcIntersect8 over 4x2 blocks (the
// native width on AVX2, where Embree emulates 16-wide packets). Frames alternate; medians
// are reported, and the ratio is against the fastest bare loop.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include "bench_common.h"
#include "common/threads.h"
#include "scene/load_scene.h"
#include "scene/scene.h"
#include "trace/render_full.h"

namespace hardline::bench {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// The same Lambert as hardline's primary preset: smooth normals interpolated from the
// mesh's vertex normals (or Embree's Ng with --normals geometric), facing the viewer.
struct BareShader {
  const SceneData& data;
  const ShadingSettings& s;
  glm::vec3 light;
  bool smooth;

  glm::vec3 operator()(const glm::vec3& dir, unsigned geom, unsigned prim, float u, float v, glm::vec3 ng) const {
    const TriangleMesh& mesh = data.meshes[geom];
    ng = glm::normalize(ng);
    if (glm::dot(ng, dir) > 0.0f) ng = -ng;
    glm::vec3 n = ng;
    if (smooth) {
      const glm::uvec3 t = mesh.triangles[prim];
      n = glm::normalize(mesh.normals[t.x] * (1.0f - u - v) + mesh.normals[t.y] * u + mesh.normals[t.z] * v);
      if (glm::dot(n, ng) < 0.0f) n = -n;
    }
    const glm::vec3 kd = data.materials[size_t(mesh.material)].base_color;
    return kd * (s.ambient_intensity + s.light_intensity * std::max(0.0f, glm::dot(n, light)));
  }
};

template <class TileFn>
void for_each_tile(int w, int h, TileFn&& fn) {
  const int tx = (w + kTileSize - 1) / kTileSize, ty = (h + kTileSize - 1) / kTileSize;
  tbb::parallel_for(0, tx * ty, [&](int t) {
    const int x0 = (t % tx) * kTileSize, y0 = (t / tx) * kTileSize;
    fn(x0, y0, std::min(x0 + kTileSize, w), std::min(y0 + kTileSize, h));
  });
}

void bare_embree1(const TraceContext& ctx, const BareShader& shade, ImageRGBf& img) {
  for_each_tile(ctx.width, ctx.height, [&](int x0, int y0, int x1, int y1) {
    RTCIntersectContext ic;
    rtcInitIntersectContext(&ic);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const glm::vec3 d = ctx.rays.direction(x + 0.5f, y + 0.5f);
        RTCRayHit rh;
        rh.ray.org_x = ctx.rays.origin.x; rh.ray.org_y = ctx.rays.origin.y; rh.ray.org_z = ctx.rays.origin.z;
        rh.ray.dir_x = d.x; rh.ray.dir_y = d.y; rh.ray.dir_z = d.z;
        rh.ray.tnear = 0.0f; rh.ray.tfar = kInf; rh.ray.time = 0.0f; rh.ray.mask = ~0u; rh.ray.id = 0; rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID; rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(ctx.scene.rtc(), &ic, &rh);
        const glm::vec3 c = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID
                                ? ctx.shading.background
                                : shade(d, rh.hit.geomID, rh.hit.primID, rh.hit.u, rh.hit.v, {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z});
        float* p = img.pixel(x, y);
        p[0] = c.x; p[1] = c.y; p[2] = c.z;
      }
  });
}

// Coherent packets of W rays over 4 x (W/4) blocks (rtcIntersect16 over 4x4, rtcIntersect8
// over 4x2). A lane outside the tile is off in `valid` and inert (tfar < tnear), since
// without AVX-512 Embree's 16-wide path ignores the mask (trace/ray_packet.h).
template <int W, class RayHitW, class Intersect>
void bare_embree_packets(const TraceContext& ctx, const BareShader& shade, ImageRGBf& img, Intersect intersect) {
  constexpr int kRows = W / 4;
  for_each_tile(ctx.width, ctx.height, [&](int x0, int y0, int x1, int y1) {
    RTCIntersectContext ic;
    rtcInitIntersectContext(&ic);
    ic.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    alignas(64) RayHitW rh;
    alignas(64) int valid[W];
    for (int by = y0; by < y1; by += kRows)
      for (int bx = x0; bx < x1; bx += 4) {
        for (int i = 0; i < W; ++i) {
          const int x = bx + (i & 3), y = by + (i >> 2);
          valid[i] = (x < x1 && y < y1) ? -1 : 0;
          const glm::vec3 d = ctx.rays.direction(x + 0.5f, y + 0.5f);
          rh.ray.org_x[i] = ctx.rays.origin.x; rh.ray.org_y[i] = ctx.rays.origin.y; rh.ray.org_z[i] = ctx.rays.origin.z;
          rh.ray.dir_x[i] = d.x; rh.ray.dir_y[i] = d.y; rh.ray.dir_z[i] = d.z;
          rh.ray.tnear[i] = 0.0f; rh.ray.tfar[i] = valid[i] ? kInf : -1.0f; rh.ray.time[i] = 0.0f; rh.ray.mask[i] = ~0u;
          rh.ray.id[i] = unsigned(i); rh.ray.flags[i] = 0;
          rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID; rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
        }
        intersect(valid, ctx.scene.rtc(), &ic, &rh);
        for (int i = 0; i < W; ++i) {
          if (!valid[i]) continue;
          const int x = bx + (i & 3), y = by + (i >> 2);
          const glm::vec3 d{rh.ray.dir_x[i], rh.ray.dir_y[i], rh.ray.dir_z[i]};
          const glm::vec3 c = rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID
                                  ? ctx.shading.background
                                  : shade(d, rh.hit.geomID[i], rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i],
                                          {rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]});
          float* p = img.pixel(x, y);
          p[0] = c.x; p[1] = c.y; p[2] = c.z;
        }
      }
  });
}

void bare_embree16(const TraceContext& ctx, const BareShader& shade, ImageRGBf& img) {
  bare_embree_packets<16, RTCRayHit16>(ctx, shade, img, rtcIntersect16);
}

void bare_embree8(const TraceContext& ctx, const BareShader& shade, ImageRGBf& img) {
  bare_embree_packets<8, RTCRayHit8>(ctx, shade, img, rtcIntersect8);
}

double hit_fraction(const ImageRGBf& img, const glm::vec3& bg) {
  size_t hits = 0;
  for (size_t i = 0; i < img.rgb.size(); i += 3)
    if (img.rgb[i] != bg.x || img.rgb[i + 1] != bg.y || img.rgb[i + 2] != bg.z) ++hits;
  return double(hits) / double(img.rgb.size() / 3);
}

}  // namespace

int trace_bench(int argc, char** argv) {
  const CliArgs args = bench_args(argc, argv, {"scene", "width", "height", "threads", "frames", "orbit", "normals"});
  const std::string normals = args.get_or("normals", "smooth");
  if (normals != "smooth" && normals != "geometric")
    throw std::invalid_argument("--normals must be smooth or geometric");
  const std::string source = args.get_or("scene", "builtin:default");
  const int width = args.get_int("width", 1024), height = args.get_int("height", 768);
  const int threads = args.get_int("threads", 0), frames = std::max(20, args.get_int("frames", 20));
  const auto limit = limit_threads(threads);

  EmbreeDevice device;
  auto scene = Scene::build(device, load_scene(source));
  Orbit orbit;
  {
    std::stringstream ss(args.get_or("orbit", "30,20,2.5"));
    char c;
    ss >> orbit.azimuth_deg >> c >> orbit.elevation_deg >> c >> orbit.distance;
    if (!ss) throw std::invalid_argument("--orbit expects AZ,EL,DIST");
  }
  const Camera camera = orbit_camera(scene->bounds(), orbit);
  const TraceContext ctx(*scene, camera, shading_preset(ShadingPreset::Primary), width, height);

  const BareShader shade{scene->data(), ctx.shading, ctx.light, normals == "smooth"};
  std::vector<double> t_hl, t_e1, t_e16, t_e8;
  ImageRGBf img(width, height), hl_img;
  render_full(ctx, hl_img);  // warm caches and the TBB pool before timing
  bare_embree16(ctx, shade, img);
  bare_embree8(ctx, shade, img);
  bare_embree1(ctx, shade, img);
  for (int f = 0; f < frames; ++f) {
    auto t0 = std::chrono::steady_clock::now();
    render_full(ctx, hl_img);
    t_hl.push_back(ms_since(t0));
    t0 = std::chrono::steady_clock::now();
    bare_embree1(ctx, shade, img);
    t_e1.push_back(ms_since(t0));
    t0 = std::chrono::steady_clock::now();
    bare_embree16(ctx, shade, img);
    t_e16.push_back(ms_since(t0));
    t0 = std::chrono::steady_clock::now();
    bare_embree8(ctx, shade, img);
    t_e8.push_back(ms_since(t0));
  }
  const double rays = double(width) * double(height);
  auto mrays = [&](const std::vector<double>& t) { return rays / (percentile(t, 0.5) * 1e3); };
  const double hl = mrays(t_hl), e1 = mrays(t_e1), e16 = mrays(t_e16), e8 = mrays(t_e8);
  nlohmann::json out;
  out["benchmark"] = "trace";
  out["scene"] = source;
  out["triangles"] = scene->triangle_count();
  out["width"] = width;
  out["height"] = height;
  out["threads"] = threads > 0 ? threads : tbb::info::default_concurrency();
  out["frames"] = frames;
  out["bare_loop_normals"] = normals;
  out["hit_fraction"] = hit_fraction(hl_img, ctx.shading.background);
  out["frame_ms"] = {{"hardline", percentile(t_hl, 0.5)}, {"embree1", percentile(t_e1, 0.5)},
                     {"embree16", percentile(t_e16, 0.5)}, {"embree8", percentile(t_e8, 0.5)}};
  out["hardline_mrays_per_s"] = hl;
  out["embree1_mrays_per_s"] = e1;
  out["embree16_mrays_per_s"] = e16;
  out["embree8_mrays_per_s"] = e8;
  out["native_ray16"] = scene->native_ray16();
  out["ratio"] = hl / std::max({e1, e16, e8});
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace hardline::bench
