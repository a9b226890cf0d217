#include "features/visibility.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/geometric.hpp>
#include <tbb/parallel_for.h>

#include "trace/ray_packet.h"

namespace hardline {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr size_t kSegmentChunk = 256;
constexpr int kMaxSamplesPerSegment = 4096;

// One depth test along a segment: three screen positions (centre, both sides) and the
// sample's own depth; results are filled in by a depth source.
struct Sample {
  uint32_t segment;
  uint16_t k, n;  // sample k of n along the segment
  glm::vec2 px[3];
  float z;
  bool in_frame;
  bool visible = false, background_side = false;
};

void init_ray16(RTCRay16& r, int i, const glm::vec3& o, const glm::vec3& d) {
  r.org_x[i] = o.x; r.org_y[i] = o.y; r.org_z[i] = o.z;
  r.dir_x[i] = d.x; r.dir_y[i] = d.y; r.dir_z[i] = d.z;
  r.tnear[i] = 0.0f; r.tfar[i] = kInf; r.time[i] = 0.0f; r.mask[i] = ~0u;
  r.id[i] = unsigned(i); r.flags[i] = 0;
}

void init_ray16(RTCRayHit16& rh, int i, const glm::vec3& o, const glm::vec3& d) {
  init_ray16(rh.ray, i, o, d);
  rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID; rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
}

// A screen position to depth-test and where its answer goes.
struct RayQuery {
  glm::vec2 px;
  uint32_t slot;  // index into the depth results (sample * 3 + side)
};

// Depth from rays cast through the query positions, 16 at a time (intersect16; the
// direction's component along the view axis is 1, so the hit distance is the depth).
// Queries arrive sorted by screen tile: neighbouring rays share BVH nodes and cache lines.
struct RayDepth {
  const Scene& scene;
  const PinholeRays& rays;
  void operator()(const std::vector<RayQuery>& queries, std::vector<float>& depth) const {
    const size_t n = queries.size();
    constexpr size_t kBlock = 512;
    tbb::parallel_for(size_t(0), (n + kBlock - 1) / kBlock, [&](size_t blk) {
      RTCIntersectContext ic;
      rtcInitIntersectContext(&ic);
      ic.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
      alignas(64) RTCRayHit16 rh;
      alignas(64) int valid[16];
      const size_t end = std::min(n, (blk + 1) * kBlock);
      for (size_t base = blk * kBlock; base < end; base += 16) {
        const int count = int(std::min<size_t>(16, end - base));
        for (int i = 0; i < 16; ++i) {
          valid[i] = i < count ? -1 : 0;
          if (i < count) init_ray16(rh, i, rays.origin, rays.direction(queries[base + i].px.x, queries[base + i].px.y));
          else disable_lane(rh, i);
        }
        intersect16(scene, valid, &ic, rh);
        for (int i = 0; i < count; ++i)
          depth[queries[base + i].slot] = rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID ? rh.ray.tfar[i] : kInf;
      }
    });
  }
};

// Depth looked up in a cast buffer (nearest pixel; outside the frame is background).
struct BufferDepth {
  const DepthBuffer& buffer;
  void operator()(const std::vector<RayQuery>& queries, std::vector<float>& depth) const {
    for (const RayQuery& q : queries) {
      const int x = int(std::floor(q.px.x)), y = int(std::floor(q.px.y));
      depth[q.slot] = x >= 0 && y >= 0 && x < buffer.width && y < buffer.height ? buffer.at(x, y) : kInf;
    }
  }
};

LineSegment piece(const LineSegment& s, float t0, float t1, FeatureType type) {
  return {s.a + t0 * (s.b - s.a), s.a + t1 * (s.b - s.a), s.strength_a + t0 * (s.strength_b - s.strength_a),
          s.strength_a + t1 * (s.strength_b - s.strength_a), type};
}

template <class DepthSource>
FeatureLines split_visible(const ScreenProjection& proj, const DepthSource& source, const FeatureLines& lines,
                           FeatureTypeMask types, float scene_radius, const VisibilityOptions& opt) {
  const float bias = opt.bias >= 0.0f ? opt.bias : 2e-3f * scene_radius;
  const float near = 1e-5f * std::max(scene_radius, 1e-6f);
  const float spacing = std::max(opt.sample_spacing_px, 0.25f);
  const bool want_contour = types & bit(FeatureType::Contour);
  const bool want_sil = types & bit(FeatureType::Silhouette);
  const size_t ns = lines.segments.size();
  const size_t chunks = (ns + kSegmentChunk - 1) / kSegmentChunk;
  const float W = float(proj.width), H = float(proj.height);
  struct Chunk {
    std::vector<Sample> samples;
    std::vector<LineSegment> clipped;  // the chunk's segments after near-plane clipping
    size_t first_slot = 0;
  };
  std::vector<Chunk> parts(chunks);

  // 1. Samples along every kept segment, per chunk of segments.
  tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
    Chunk& ch = parts[ci];
    const size_t s0 = ci * kSegmentChunk, s1 = std::min(ns, s0 + kSegmentChunk);
    ch.clipped.reserve(s1 - s0);
    for (size_t si = s0; si < s1; ++si) {
      LineSegment s = lines.segments[si];
      const uint32_t local = uint32_t(ch.clipped.size());
      ch.clipped.push_back(s);
      const bool keep = (types & bit(s.type)) || (s.type == FeatureType::Contour && want_sil);
      if (!keep) continue;
      const float za = glm::dot(s.a - proj.rays.origin, proj.rays.forward);
      const float zb = glm::dot(s.b - proj.rays.origin, proj.rays.forward);
      if (za < near && zb < near) continue;
      if (za < near || zb < near) {  // clip to the space in front of the eye
        const float t = (near - za) / (zb - za);
        s = za < near ? piece(s, t, 1.0f, s.type) : piece(s, 0.0f, t, s.type);
        ch.clipped.back() = s;
      }
      glm::vec2 pa, pb;
      float da, db;
      proj.project(s.a, pa, da);
      proj.project(s.b, pb, db);
      if ((pa.x < 0 && pb.x < 0) || (pa.y < 0 && pb.y < 0) || (pa.x > W && pb.x > W) || (pa.y > H && pb.y > H))
        continue;  // wholly off one side of the frame
      const glm::vec2 d = pb - pa;
      const float len = glm::length(d);
      const int n = std::clamp(int(std::ceil(len / spacing)), 1, kMaxSamplesPerSegment);
      const glm::vec2 side = len > 1e-6f ? glm::vec2(-d.y, d.x) * (opt.side_offset_px / len) : glm::vec2(0.0f);
      for (int k = 0; k < n; ++k) {
        const float t = (float(k) + 0.5f) / float(n);
        Sample sm;
        sm.segment = local;
        sm.k = uint16_t(k);
        sm.n = uint16_t(n);
        glm::vec2 c;
        if (!proj.project(s.a + t * (s.b - s.a), c, sm.z)) continue;
        sm.px[0] = c;
        sm.px[1] = c + side;
        sm.px[2] = c - side;
        sm.in_frame = c.x >= 0.0f && c.y >= 0.0f && c.x < W && c.y < H;
        if (sm.in_frame) ch.samples.push_back(sm);
      }
    }
  });

  // 2. Depth at the samples: contours test both sides too (grazing surface, silhouettes),
  // other lines only their centre. Queries are bucketed by 32-pixel screen tile first.
  size_t slots = 0;
  for (Chunk& ch : parts) {
    ch.first_slot = slots;
    slots += ch.samples.size() * 3;
  }
  std::vector<float> depth(slots, kInf);
  {
    constexpr int kTile = 32;
    const int tx = (proj.width + kTile - 1) / kTile, ty = (proj.height + kTile - 1) / kTile;
    auto tile_of = [&](glm::vec2 p) {
      const int x = std::clamp(int(p.x) / kTile, 0, tx - 1), y = std::clamp(int(p.y) / kTile, 0, ty - 1);
      return size_t(y * tx + x);
    };
    std::vector<uint32_t> start(size_t(tx * ty) + 1, 0);
    auto for_each_query = [&](auto&& fn) {
      for (const Chunk& ch : parts)
        for (size_t i = 0; i < ch.samples.size(); ++i) {
          const Sample& sm = ch.samples[i];
          const bool sides = ch.clipped[sm.segment].type == FeatureType::Contour;
          for (int j = 0; j < (sides ? 3 : 1); ++j) fn(sm.px[j], uint32_t(ch.first_slot + i * 3 + size_t(j)));
        }
    };
    for_each_query([&](glm::vec2 p, uint32_t) { ++start[tile_of(p) + 1]; });
    for (size_t t = 0; t + 1 < start.size(); ++t) start[t + 1] += start[t];
    std::vector<RayQuery> queries(start.back());
    for_each_query([&](glm::vec2 p, uint32_t slot) { queries[start[tile_of(p)]++] = {p, slot}; });
    source(queries, depth);
  }

  // 3. Runs of visible samples along a segment become its visible pieces.
  std::vector<std::vector<LineSegment>> out_parts(chunks);
  tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
    Chunk& ch = parts[ci];
    std::vector<Sample>& samples = ch.samples;
    for (size_t i = 0; i < samples.size(); ++i) {
      Sample& sm = samples[i];
      const float* d = &depth[ch.first_slot + i * 3];
      const float need = sm.z * (1.0f - opt.depth_eps) - bias;
      sm.visible = d[0] >= need || d[1] >= need || d[2] >= need;
      const bool sides = ch.clipped[sm.segment].type == FeatureType::Contour;
      sm.background_side = sides && (d[1] == kInf || d[2] == kInf);
      if (!sides) sm.visible = d[0] >= need;
    }
    std::vector<LineSegment>& out = out_parts[ci];
    auto flush_runs = [&](size_t first, size_t last, bool silhouette_pass) {
      const LineSegment& s = ch.clipped[samples[first].segment];
      const FeatureType type = silhouette_pass ? FeatureType::Silhouette : s.type;
      int run_start = -1;
      for (size_t i = first; i <= last + 1; ++i) {
        const bool on = i <= last && samples[i].visible && (!silhouette_pass || samples[i].background_side);
        // Off-frame samples were dropped: a gap in k ends a run too.
        const bool joined = on && run_start >= 0 && samples[i].k == samples[i - 1].k + 1;
        if (run_start >= 0 && !joined) {
          const Sample& a = samples[size_t(run_start)];
          const Sample& b = samples[i - 1];
          out.push_back(piece(s, float(a.k) / float(a.n), float(b.k + 1) / float(b.n), type));
          run_start = -1;
        }
        if (on && run_start < 0) run_start = int(i);
      }
    };
    for (size_t i = 0; i < samples.size();) {
      size_t j = i;
      while (j + 1 < samples.size() && samples[j + 1].segment == samples[i].segment) ++j;
      const FeatureType t = ch.clipped[samples[i].segment].type;
      if (t != FeatureType::Contour || want_contour) flush_runs(i, j, false);
      if (t == FeatureType::Contour && want_sil) flush_runs(i, j, true);
      i = j + 1;
    }
  });
  FeatureLines result;
  for (const auto& p : out_parts) result.append(p);
  return result;
}

// The same test against a cast depth buffer, in one pass: each sample looks its depth up
// as it is made (no query list, no sort by tile: a buffer lookup gains nothing from
// coherence), and each segment's runs are cut at once. Same samples, same arithmetic and
// the same pieces in the same order as split_visible with BufferDepth.
FeatureLines split_visible_buffer(const ScreenProjection& proj, const DepthBuffer& buffer, const FeatureLines& lines,
                                  FeatureTypeMask types, float scene_radius, const VisibilityOptions& opt) {
  const float bias = opt.bias >= 0.0f ? opt.bias : 2e-3f * scene_radius;
  const float near = 1e-5f * std::max(scene_radius, 1e-6f);
  const float spacing = std::max(opt.sample_spacing_px, 0.25f);
  const bool want_contour = types & bit(FeatureType::Contour);
  const bool want_sil = types & bit(FeatureType::Silhouette);
  const size_t ns = lines.segments.size();
  const size_t chunks = (ns + kSegmentChunk - 1) / kSegmentChunk;
  const float W = float(proj.width), H = float(proj.height);
  const int bw = buffer.width, bh = buffer.height;
  const float* const depth = buffer.depth.data();
  auto lookup = [&](glm::vec2 p) {
    const int x = int(std::floor(p.x)), y = int(std::floor(p.y));
    return x >= 0 && y >= 0 && x < bw && y < bh ? depth[size_t(y) * size_t(bw) + size_t(x)] : kInf;
  };
  std::vector<std::vector<LineSegment>> out_parts(chunks);
  tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
    std::vector<LineSegment>& out = out_parts[ci];
    std::vector<LineSegment> sil;  // a segment's silhouette pieces, after its own pieces
    const size_t s0 = ci * kSegmentChunk, s1 = std::min(ns, s0 + kSegmentChunk);
    for (size_t si = s0; si < s1; ++si) {
      LineSegment s = lines.segments[si];
      const bool keep = (types & bit(s.type)) || (s.type == FeatureType::Contour && want_sil);
      if (!keep) continue;
      const float za = glm::dot(s.a - proj.rays.origin, proj.rays.forward);
      const float zb = glm::dot(s.b - proj.rays.origin, proj.rays.forward);
      if (za < near && zb < near) continue;
      if (za < near || zb < near) {  // clip to the space in front of the eye
        const float t = (near - za) / (zb - za);
        s = za < near ? piece(s, t, 1.0f, s.type) : piece(s, 0.0f, t, s.type);
      }
      glm::vec2 pa, pb;
      float da, db;
      proj.project(s.a, pa, da);
      proj.project(s.b, pb, db);
      if ((pa.x < 0 && pb.x < 0) || (pa.y < 0 && pb.y < 0) || (pa.x > W && pb.x > W) || (pa.y > H && pb.y > H))
        continue;  // wholly off one side of the frame
      const glm::vec2 d = pb - pa;
      const float len = glm::length(d);
      const int n = std::clamp(int(std::ceil(len / spacing)), 1, kMaxSamplesPerSegment);
      const glm::vec2 side = len > 1e-6f ? glm::vec2(-d.y, d.x) * (opt.side_offset_px / len) : glm::vec2(0.0f);
      const bool contour = s.type == FeatureType::Contour;
      const bool own_pass = !contour || want_contour, sil_pass = contour && want_sil;
      // Open runs: first and last sample index, -1 when none.
      int own_a = -1, own_b = -1, sil_a = -1, sil_b = -1;
      const FeatureType own_type = s.type;
      auto flush = [&](int& a, int& b, FeatureType type, std::vector<LineSegment>& dst) {
        if (a >= 0) dst.push_back(piece(s, float(a) / float(n), float(b + 1) / float(n), type));
        a = b = -1;
      };
      sil.clear();
      for (int k = 0; k < n; ++k) {
        const float t = (float(k) + 0.5f) / float(n);
        glm::vec2 c;
        float z;
        bool visible = false, background_side = false, present = false;
        if (proj.project(s.a + t * (s.b - s.a), c, z) && c.x >= 0.0f && c.y >= 0.0f && c.x < W && c.y < H) {
          present = true;
          const float need = z * (1.0f - opt.depth_eps) - bias;
          const float d0 = lookup(c);
          if (contour) {
            const float d1 = lookup(c + side), d2 = lookup(c - side);
            visible = d0 >= need || d1 >= need || d2 >= need;
            background_side = d1 == kInf || d2 == kInf;
          } else {
            visible = d0 >= need;
          }
        }
        // A dropped (off-frame) sample ends a run too.
        const bool own_on = present && visible;
        if (own_pass) {
          if (own_on && own_a >= 0 && own_b == k - 1)
            own_b = k;
          else {
            flush(own_a, own_b, own_type, out);
            if (own_on) own_a = own_b = k;
          }
        }
        if (sil_pass) {
          const bool on = own_on && background_side;
          if (on && sil_a >= 0 && sil_b == k - 1)
            sil_b = k;
          else {
            flush(sil_a, sil_b, FeatureType::Silhouette, sil);
            if (on) sil_a = sil_b = k;
          }
        }
      }
      if (own_pass) flush(own_a, own_b, own_type, out);
      if (sil_pass) {
        flush(sil_a, sil_b, FeatureType::Silhouette, sil);
        out.insert(out.end(), sil.begin(), sil.end());
      }
    }
  });
  FeatureLines result;
  for (const auto& p : out_parts) result.append(p);
  return result;
}

}  // namespace

ScreenProjection::ScreenProjection(const Camera& camera, int w, int h) : ScreenProjection(PinholeRays(camera, w, h), w, h) {}

ScreenProjection::ScreenProjection(const PinholeRays& r, int w, int h) : rays(r), width(w), height(h) {
  right_n = rays.right / glm::dot(rays.right, rays.right);
  down_n = rays.down / glm::dot(rays.down, rays.down);
}

bool ScreenProjection::project(const glm::vec3& p, glm::vec2& px, float& depth) const {
  const glm::vec3 d = p - rays.origin;
  depth = glm::dot(d, rays.forward);
  if (!(depth > 0.0f)) return false;
  const glm::vec3 q = d / depth - rays.corner;  // in the image plane at distance 1
  px = {glm::dot(q, right_n), glm::dot(q, down_n)};
  return true;
}

bool DepthBuffer::background(int x, int y) const {
  return x < 0 || y < 0 || x >= width || y >= height || at(x, y) == kInf;
}

namespace {

// Primary rays over 4x4 blocks, 16x16 tiles in parallel: `trace(valid, context, packet)`
// traces one packet and `hit(i, packet)` says what lane i found (the depth or kInf).
template <class Packet, class Trace, class Hit>
DepthBuffer cast_primary(const Camera& camera, int width, int height, Trace&& trace, Hit&& hit) {
  const PinholeRays rays(camera, width, height);
  DepthBuffer buf;
  buf.width = width;
  buf.height = height;
  buf.depth.assign(size_t(width) * size_t(height), kInf);
  constexpr int kTile = 16;
  const int tx = (width + kTile - 1) / kTile, ty = (height + kTile - 1) / kTile;
  tbb::parallel_for(0, tx * ty, [&](int t) {
    const int x0 = (t % tx) * kTile, y0 = (t / tx) * kTile;
    const int x1 = std::min(x0 + kTile, width), y1 = std::min(y0 + kTile, height);
    RTCIntersectContext ic;
    rtcInitIntersectContext(&ic);
    ic.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    alignas(64) Packet packet;
    alignas(64) int valid[16];
    for (int by = y0; by < y1; by += 4)
      for (int bx = x0; bx < x1; bx += 4) {
        for (int i = 0; i < 16; ++i) {
          const int x = bx + (i & 3), y = by + (i >> 2);
          valid[i] = x < x1 && y < y1 ? -1 : 0;
          if (valid[i]) init_ray16(packet, i, rays.origin, rays.direction(float(x) + 0.5f, float(y) + 0.5f));
          else disable_lane(packet, i);
        }
        trace(valid, &ic, packet);
        for (int i = 0; i < 16; ++i) {
          if (!valid[i]) continue;
          const int x = bx + (i & 3), y = by + (i >> 2);
          buf.depth[size_t(y) * size_t(width) + size_t(x)] = hit(i, packet);
        }
      }
  });
  return buf;
}

}  // namespace

DepthBuffer cast_coverage_buffer(const Scene& scene, const Camera& camera, int width, int height) {
  return cast_primary<RTCRay16>(
      camera, width, height,
      [&](const int* valid, RTCIntersectContext* ic, RTCRay16& r) { occluded16(scene, valid, ic, r); },
      [](int i, const RTCRay16& r) { return r.tfar[i] < 0.0f ? 0.0f : kInf; });  // tfar -inf: occluded
}

DepthBuffer cast_depth_buffer(const Scene& scene, const Camera& camera, int width, int height) {
  return cast_primary<RTCRayHit16>(
      camera, width, height,
      [&](const int* valid, RTCIntersectContext* ic, RTCRayHit16& rh) { intersect16(scene, valid, ic, rh); },
      [](int i, const RTCRayHit16& rh) { return rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID ? kInf : rh.ray.tfar[i]; });
}

FeatureLines visible_lines(const Scene& scene, const Camera& camera, int width, int height, const FeatureLines& lines,
                           FeatureTypeMask types, const VisibilityOptions& options) {
  const ScreenProjection proj(camera, width, height);
  return split_visible(proj, RayDepth{scene, proj.rays}, lines, types, scene.bounds().radius(), options);
}

FeatureLines visible_lines(const DepthBuffer& depth, const Camera& camera, const FeatureLines& lines,
                           FeatureTypeMask types, float scene_radius, const VisibilityOptions& options) {
  const ScreenProjection proj(camera, depth.width, depth.height);
  return split_visible_buffer(proj, depth, lines, types, scene_radius, options);
}

}  // namespace hardline
