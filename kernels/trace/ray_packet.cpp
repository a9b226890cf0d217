#include "trace/ray_packet.h"

namespace hardline {

namespace {

// Lanes [h*8, h*8+8) of a 16-wide SOA packet to and from an 8-wide one.
void copy_ray(const RTCRay16& from, int h, RTCRay8& to) {
  for (int i = 0; i < 8; ++i) {
    const int j = h * 8 + i;
    to.org_x[i] = from.org_x[j]; to.org_y[i] = from.org_y[j]; to.org_z[i] = from.org_z[j];
    to.tnear[i] = from.tnear[j];
    to.dir_x[i] = from.dir_x[j]; to.dir_y[i] = from.dir_y[j]; to.dir_z[i] = from.dir_z[j];
    to.time[i] = from.time[j]; to.tfar[i] = from.tfar[j];
    to.mask[i] = from.mask[j]; to.id[i] = from.id[j]; to.flags[i] = from.flags[j];
  }
}

// Calls trace(h, valid8) for each 8-lane half h of a 16-lane packet with a lane on.
template <class Trace>
void for_each_half(const int* valid, Trace&& trace) {
  for (int h = 0; h < 2; ++h) {
    alignas(32) int valid8[8];
    bool any = false;
    for (int i = 0; i < 8; ++i) any |= (valid8[i] = valid[h * 8 + i]) != 0;
    if (any) trace(h, valid8);
  }
}

}  // namespace

void intersect16(const Scene& scene, const int* valid, RTCIntersectContext* context, RTCRayHit16& rh) {
  if (scene.native_ray16()) {
    rtcIntersect16(valid, scene.rtc(), context, &rh);
    return;
  }
  for_each_half(valid, [&](int h, const int* valid8) {
    alignas(32) RTCRayHit8 half;
    copy_ray(rh.ray, h, half.ray);
    for (int i = 0; i < 8; ++i) {
      half.hit.geomID[i] = rh.hit.geomID[h * 8 + i];
      half.hit.instID[0][i] = rh.hit.instID[0][h * 8 + i];
    }
    rtcIntersect8(valid8, scene.rtc(), context, &half);
    for (int i = 0; i < 8; ++i) {
      if (!valid8[i]) continue;
      const int j = h * 8 + i;
      rh.ray.tfar[j] = half.ray.tfar[i];
      rh.hit.Ng_x[j] = half.hit.Ng_x[i]; rh.hit.Ng_y[j] = half.hit.Ng_y[i]; rh.hit.Ng_z[j] = half.hit.Ng_z[i];
      rh.hit.u[j] = half.hit.u[i]; rh.hit.v[j] = half.hit.v[i];
      rh.hit.primID[j] = half.hit.primID[i]; rh.hit.geomID[j] = half.hit.geomID[i];
      rh.hit.instID[0][j] = half.hit.instID[0][i];
    }
  });
}

void occluded16(const Scene& scene, const int* valid, RTCIntersectContext* context, RTCRay16& ray) {
  if (scene.native_ray16()) {
    rtcOccluded16(valid, scene.rtc(), context, &ray);
    return;
  }
  for_each_half(valid, [&](int h, const int* valid8) {
    alignas(32) RTCRay8 half;
    copy_ray(ray, h, half);
    rtcOccluded8(valid8, scene.rtc(), context, &half);
    for (int i = 0; i < 8; ++i)
      if (valid8[i]) ray.tfar[h * 8 + i] = half.tfar[i];
  });
}

}  // namespace hardline
