#include <cmath>
#include <limits>
#include <stdexcept>

#include <glm/geometric.hpp>

#include "trace/optics.h"
#include "trace/ray_packet.h"
#include "trace/sample_hash.h"
#include "trace/surface.h"
#include "trace/trace_context.h"
#include "trace/volume_render.h"

namespace hardline {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kPathCutoff = 0.01f;  // glass branches weighing less than this are dropped
constexpr uint32_t kPurposeAO = 1;
constexpr uint32_t kPurposePixel = 2;  // the sub-pixel position of samples past the first

// SciVis shading of an opaque point: ambient scaled by AO, Lambert + Phong from the light.
inline glm::vec3 shade_opaque(const TraceContext& ctx, const SurfacePoint& sp, const glm::vec3& dir, float shadow_vis,
                              float ao_vis) {
  const ShadingSettings& s = ctx.shading;
  const float ndl = std::max(0.0f, glm::dot(sp.normal, ctx.light));
  glm::vec3 c = sp.base_color * (s.ambient_intensity * ao_vis + s.light_intensity * ndl * shadow_vis);
  if (s.specular && sp.material->specular > 0.0f && ndl > 0.0f && shadow_vis > 0.0f) {
    const glm::vec3 r = reflect_dir(-ctx.light, sp.normal);
    const float rv = std::max(0.0f, -glm::dot(r, glm::normalize(dir)));
    c += glm::vec3(sp.material->specular * s.light_intensity * shadow_vis * std::pow(rv, sp.material->shininess));
  }
  return c;
}

// What a later frame needs to show this opaque point again (reuse/surface_sample.h): its
// radiance less the highlight, which shade_opaque adds for the view.
inline SurfaceSample surface_sample(const TraceContext& ctx, const SurfacePoint& sp, float shadow_vis, float ao_vis,
                                    int ao_samples) {
  const ShadingSettings& s = ctx.shading;
  const float ndl = std::max(0.0f, glm::dot(sp.normal, ctx.light));
  SurfaceSample out;
  out.position = sp.position;
  out.normal = pack_unit_vector(sp.normal);
  out.geometric = pack_unit_vector(sp.geometric);
  pack_diffuse(sp.base_color * (s.ambient_intensity * ao_vis + s.light_intensity * ndl * shadow_vis), out.diffuse);
  out.material = uint16_t(sp.material - ctx.scene.data().materials.data());
  out.ao_samples = uint8_t(std::min(ao_samples, 255));
  out.flags = uint8_t(SurfaceSample::kReusable | (ndl > 0.0f && shadow_vis > 0.0f ? SurfaceSample::kLit : 0));
  return out;
}

// shade_opaque with full visibility and no specular, from the hit alone: what the fast
// presets need per pixel (the same value as surface_at + shade_opaque, less work).
inline glm::vec3 lambert(const TraceContext& ctx, const TriangleMesh& mesh, const Material& mat, unsigned prim,
                         float u, float v, const glm::vec3& dir, const glm::vec3& ng) {
  const glm::uvec3 t = mesh.triangles[prim];
  const float w = 1.0f - u - v;
  glm::vec3 n = mesh.normals[t.x] * w + mesh.normals[t.y] * u + mesh.normals[t.z] * v;
  const float len = glm::length(n);
  const glm::vec3 facing = glm::dot(ng, dir) < 0.0f ? ng : -ng;  // the side the ray sees
  n = len > 0.0f ? n / len : glm::normalize(facing);
  if (glm::dot(n, facing) < 0.0f) n = -n;
  glm::vec3 base = mat.base_color;
  if (mat.base_color_texture >= 0 && !mesh.uvs.empty()) {
    const glm::vec2 uv = mesh.uvs[t.x] * w + mesh.uvs[t.y] * u + mesh.uvs[t.z] * v;
    base *= sample_texture(ctx.scene.data().textures[size_t(mat.base_color_texture)], uv);
  }
  const ShadingSettings& s = ctx.shading;
  return base * (s.ambient_intensity + s.light_intensity * std::max(0.0f, glm::dot(n, ctx.light)));
}

void init_ray(RTCRay& r, const glm::vec3& o, const glm::vec3& d, float tnear, float tfar, unsigned mask) {
  r.org_x = o.x; r.org_y = o.y; r.org_z = o.z; r.tnear = tnear;
  r.dir_x = d.x; r.dir_y = d.y; r.dir_z = d.z; r.time = 0.0f;
  r.tfar = tfar; r.mask = mask; r.id = 0; r.flags = 0;
}

// Out of line: rare, and inlined into the packet loop it would crowd the hot path's registers.
[[gnu::noinline]] glm::vec3 shade_glass(const TraceContext& ctx, const SurfacePoint& sp, const glm::vec3& dir_unit,
                                        int depth, float weight, RayCounters& counters) {
  if (depth >= ctx.shading.bounces) return ctx.shading.background;
  const float ior = sp.material->ior;
  const float eta = sp.front_face ? 1.0f / ior : ior;
  const glm::vec3& n = sp.normal;
  const float fr = fresnel_dielectric(-glm::dot(dir_unit, n), eta);
  glm::vec3 c(0.0f);
  if (fr * weight > kPathCutoff)
    c += fr * trace_path(ctx, sp.position + sp.geometric * ctx.epsilon, reflect_dir(dir_unit, n), depth + 1,
                         weight * fr, counters);
  glm::vec3 t;
  if (fr < 1.0f && (1.0f - fr) * weight > kPathCutoff && refract_dir(dir_unit, n, eta, t))
    c += (1.0f - fr) * sp.base_color *
         trace_path(ctx, sp.position - sp.geometric * ctx.epsilon, t, depth + 1, weight * (1.0f - fr), counters);
  return c;
}

}  // namespace

TraceContext::TraceContext(const Scene& scene_, const Camera& camera, const ShadingSettings& shading_, int width_,
                           int height_)
    : scene(scene_), rays(camera, width_, height_), shading(shading_), width(width_), height(height_) {
  if (shading.ao_samples < 0 || shading.ao_samples > 1024)
    throw std::invalid_argument("ao-samples must be in [0, 1024], got " + std::to_string(shading.ao_samples));
  if (shading.bounces < 0 || shading.bounces > 64)
    throw std::invalid_argument("bounces must be in [0, 64], got " + std::to_string(shading.bounces));
  if (!(shading.ao_distance > 0.0f) || !std::isfinite(shading.ao_distance))
    throw std::invalid_argument("AO distance must be a positive number");
  if (width > 65535 || height > 65535) throw std::invalid_argument("frame size must be at most 65535 pixels a side");
  const float radius = std::max(scene.bounds().radius(), 1e-6f);
  epsilon = radius * 1e-4f;
  ao_distance = shading.ao_distance * radius;
  const float len = glm::length(shading.light_direction);
  if (!(len > 0.0f) || !std::isfinite(len)) throw std::invalid_argument("light direction must be a non-zero vector");
  light = shading.light_direction / len;
}

glm::vec3 trace_path(const TraceContext& ctx, const glm::vec3& origin, const glm::vec3& dir, int depth, float weight,
                     RayCounters& counters) {
  RTCIntersectContext ic;
  rtcInitIntersectContext(&ic);
  RTCRayHit rh;
  init_ray(rh.ray, origin, dir, 0.0f, kInf, ~0u);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(ctx.scene.rtc(), &ic, &rh);
  ++counters.secondary;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return ctx.shading.background;
  const SurfacePoint sp = surface_at(ctx.scene.data(), rh.hit.geomID, rh.hit.primID, rh.hit.u, rh.hit.v, origin, dir,
                                     rh.ray.tfar, {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z});
  if (sp.material->kind == MaterialKind::Glass) return shade_glass(ctx, sp, dir, depth, weight, counters);
  float shadow_vis = 1.0f;
  if (ctx.shading.shadows) {
    RTCRay sr;
    init_ray(sr, sp.position + sp.geometric * ctx.epsilon, ctx.light, 0.0f, kInf, kMaskOpaque);
    rtcOccluded1(ctx.scene.rtc(), &ic, &sr);
    ++counters.shadow;
    shadow_vis = sr.tfar < 0.0f ? 0.0f : 1.0f;
  }
  // Seen through glass, surfaces get unoccluded ambient: AO there costs much and shows little.
  return shade_opaque(ctx, sp, dir, shadow_vis, 1.0f);
}

namespace {

// The packet core, shared by pixel lists and 4x4 blocks: `lane(i, x, y)` says whether lane
// i is on and which pixel it traces, `emit(i, colour)` takes each on lane's result.
// `coherent`: the lanes are neighbouring pixels, so primary and shadow rays are traversed
// as one packet; scattered lanes (a sparse adaptive bucket) let Embree trace them apart,
// since a packet's traversal visits the union of its rays' paths.
// `surfaces`: null, or each lane's SurfaceSample (reusable only for an opaque mesh hit).
template <class Lane, class Emit>
inline void shade_lanes(const TraceContext& ctx, Lane&& lane, Emit&& emit, RayCounters& counters, bool coherent,
                        SurfaceSample* surfaces = nullptr) {
  const RTCIntersectContextFlags ray_flags =
      coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  const SceneData& data = ctx.scene.data();
  alignas(64) int valid[16];
  alignas(64) RTCRayHit16 rh;
  uint16_t px[16], py[16];
  int count = 0;
  // Locals, not ctx members: stores into the ray packet would otherwise force reloads.
  const glm::vec3 o = ctx.rays.origin, corner = ctx.rays.corner, right = ctx.rays.right, down = ctx.rays.down;
  for (int i = 0; i < 16; ++i) {
    int x = 0, y = 0;
    const bool on = lane(i, x, y);
    valid[i] = on ? -1 : 0;
    count += on ? 1 : 0;
    px[i] = uint16_t(x);
    py[i] = uint16_t(y);
    if (!on) {
      disable_lane(rh, i);
      continue;
    }
    float sx = 0.5f, sy = 0.5f;
    if (ctx.sample_index > 0) {  // antialiasing: a stratified point in the pixel, shifted per pixel
      const UnitSquarePoint at = stratified_point(ctx.sample_index, sample_seed(uint32_t(x), uint32_t(y), 0, kPurposePixel));
      sx = at.u1;
      sy = at.u2;
    }
    const glm::vec3 d = corner + right * (float(x) + sx) + down * (float(y) + sy);
    rh.ray.org_x[i] = o.x; rh.ray.org_y[i] = o.y; rh.ray.org_z[i] = o.z;
    rh.ray.dir_x[i] = d.x; rh.ray.dir_y[i] = d.y; rh.ray.dir_z[i] = d.z;
    rh.ray.tnear[i] = 0.0f; rh.ray.tfar[i] = kInf; rh.ray.time[i] = 0.0f;
    rh.ray.mask[i] = ~0u; rh.ray.id[i] = unsigned(i); rh.ray.flags[i] = 0;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID; rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  if (count == 0) return;
  if (surfaces)  // lanes past a short packet's count are not the caller's
    for (int i = 0; i < 16; ++i)
      if (valid[i]) surfaces[i].flags = 0;
  RTCIntersectContext ic;
  rtcInitIntersectContext(&ic);
  ic.flags = ray_flags;
  intersect16(ctx.scene, valid, &ic, rh);
  counters.primary += uint64_t(count);
  // Volume scenes (trace/volume_render.h): the volume in front of each hit (or to the box
  // exit on a miss), composited over whatever the lane emits.
  glm::vec4 vol[16];
  const bool volume = volume_lanes(ctx, valid, rh, vol);
  if (volume || !ctx.reusable_look || data.materials.size() > 65535) surfaces = nullptr;  // along the view ray: nothing to keep
  auto emit_lane = [&](int i, const glm::vec3& c) {
    emit(i, volume ? glm::vec3(vol[i]) + (1.0f - vol[i].a) * c : c);
  };

  // Opaque hits that need occlusion rays are shaded together so those rays go out as
  // packets too; without shadows or AO they are shaded at once.
  const bool occlusion = ctx.shading.shadows || ctx.shading.ao_samples > 0;
  SurfacePoint sp[16];
  alignas(64) int opaque[16];
  int opaque_count = 0;
  for (int i = 0; i < 16; ++i) {
    opaque[i] = 0;
    if (!valid[i]) continue;
    if (rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) {
      emit_lane(i, ctx.shading.background);
      continue;
    }
    const glm::vec3 dir{rh.ray.dir_x[i], rh.ray.dir_y[i], rh.ray.dir_z[i]};
    if (!occlusion && !ctx.shading.specular) {  // Lambert only: the normal and the base colour, nothing else
      const TriangleMesh& mesh = data.meshes[rh.hit.geomID[i]];
      const Material& mat = data.materials[size_t(mesh.material)];
      if (mat.kind == MaterialKind::Opaque) {
        emit_lane(i, lambert(ctx, mesh, mat, rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i], dir,
                             {rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]}));
        continue;
      }
    }
    sp[i] = surface_at(data, rh.hit.geomID[i], rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i], o, dir, rh.ray.tfar[i],
                       {rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]});
    if (sp[i].material->kind == MaterialKind::Glass) {
      emit_lane(i, shade_glass(ctx, sp[i], glm::normalize(dir), 0, 1.0f, counters));
    } else if (!occlusion) {
      emit_lane(i, shade_opaque(ctx, sp[i], dir, 1.0f, 1.0f));
      if (surfaces) surfaces[i] = surface_sample(ctx, sp[i], 1.0f, 1.0f, 0);
    } else {
      opaque[i] = -1;
      ++opaque_count;
    }
  }
  if (opaque_count == 0) return;

  float shadow_vis[16], ao_vis[16];
  for (int i = 0; i < 16; ++i) shadow_vis[i] = ao_vis[i] = 1.0f;
  RTCIntersectContext oc;
  rtcInitIntersectContext(&oc);
  alignas(64) RTCRay16 sr;
  auto set_ray = [&](int i, const glm::vec3& d, float tfar) {
    const glm::vec3 so = sp[i].position + sp[i].geometric * ctx.epsilon;
    sr.org_x[i] = so.x; sr.org_y[i] = so.y; sr.org_z[i] = so.z; sr.tnear[i] = 0.0f;
    sr.dir_x[i] = d.x; sr.dir_y[i] = d.y; sr.dir_z[i] = d.z; sr.time[i] = 0.0f;
    sr.tfar[i] = tfar; sr.mask[i] = kMaskOpaque; sr.id[i] = unsigned(i); sr.flags[i] = 0;
  };
  for (int i = 0; i < 16; ++i)
    if (!opaque[i]) disable_lane(sr, i);
  if (ctx.shading.shadows) {
    for (int i = 0; i < 16; ++i)
      if (opaque[i]) set_ray(i, ctx.light, kInf);
    oc.flags = ray_flags;  // parallel rays, from nearby points when the pixels are
    occluded16(ctx.scene, opaque, &oc, sr);
    counters.shadow += uint64_t(opaque_count);
    for (int i = 0; i < 16; ++i)
      if (opaque[i]) shadow_vis[i] = sr.tfar[i] < 0.0f ? 0.0f : 1.0f;
  }
  const int n_ao = ctx.shading.ao_samples;
  if (n_ao > 0) {
    int unoccluded[16] = {0};
    oc.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    uint32_t pixel_seed[16];
    for (int i = 0; i < 16; ++i) pixel_seed[i] = opaque[i] ? sample_seed(px[i], py[i], 0, kPurposeAO) : 0;
    const uint32_t first_ao = ctx.sample_index * uint32_t(n_ao);  // later samples go on along the sequence
    for (int s = 0; s < n_ao; ++s) {
      for (int i = 0; i < 16; ++i)
        if (opaque[i])
          set_ray(i, cosine_hemisphere(sp[i].normal, stratified_point(first_ao + uint32_t(s), pixel_seed[i])),
                  ctx.ao_distance);
      occluded16(ctx.scene, opaque, &oc, sr);
      for (int i = 0; i < 16; ++i)
        if (opaque[i] && sr.tfar[i] >= 0.0f) ++unoccluded[i];
    }
    counters.ao += uint64_t(opaque_count) * uint64_t(n_ao);
    for (int i = 0; i < 16; ++i)
      if (opaque[i]) ao_vis[i] = float(unoccluded[i]) / float(n_ao);
  }
  for (int i = 0; i < 16; ++i)
    if (opaque[i]) {
      emit_lane(i, shade_opaque(ctx, sp[i], {rh.ray.dir_x[i], rh.ray.dir_y[i], rh.ray.dir_z[i]}, shadow_vis[i], ao_vis[i]));
      if (surfaces) surfaces[i] = surface_sample(ctx, sp[i], shadow_vis[i], ao_vis[i], n_ao);
    }
}

}  // namespace

void shade_packet(const TraceContext& ctx, const PixelCoord* pixels, int count, glm::vec3* out,
                  RayCounters& counters, SurfaceSample* surfaces) {
  // Coherent when the pixels fit an 8x8 window (a 4x4 block and its neighbours).
  int x0 = 65535, y0 = 65535, x1 = 0, y1 = 0;
  for (int i = 0; i < count; ++i) {
    x0 = std::min(x0, int(pixels[i].x)); x1 = std::max(x1, int(pixels[i].x));
    y0 = std::min(y0, int(pixels[i].y)); y1 = std::max(y1, int(pixels[i].y));
  }
  const bool coherent = x1 - x0 < 8 && y1 - y0 < 8;
  shade_lanes(
      ctx,
      [&](int i, int& x, int& y) {
        if (i >= count) return false;
        x = pixels[i].x;
        y = pixels[i].y;
        return true;
      },
      [&](int i, const glm::vec3& c) { out[i] = c; }, counters, coherent, surfaces);
}

void shade_block(const TraceContext& ctx, int x0, int y0, ImageRGBf& image, RayCounters& counters) {
  const int x_end = std::min(x0 + 4, ctx.width), y_end = std::min(y0 + 4, ctx.height);
  shade_lanes(
      ctx,
      [&](int i, int& x, int& y) {
        x = x0 + (i & 3);
        y = y0 + (i >> 2);
        return x < x_end && y < y_end;
      },
      [&](int i, const glm::vec3& c) {
        float* p = image.pixel(x0 + (i & 3), y0 + (i >> 2));
        p[0] = c.x; p[1] = c.y; p[2] = c.z;
      },
      counters, true);
}

}  // namespace hardline
