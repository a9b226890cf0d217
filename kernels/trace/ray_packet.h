#pragma once
// 16-wide Embree packets on every ISA.
// Embree traces 16-wide packets natively only on AVX-512. Elsewhere (AVX2) rtcIntersect16
// and rtcOccluded16 go through its ray-stream path, which gathers the lanes, ignores the
// valid mask and skips a lane only when tnear > tfar; on a 2-core AVX2 EPYC a bare loop of
// it ran 11 % slower than two native 8-wide packets (hardline-bench trace). So: lanes off in `valid` are also made
// inert (disable_lane), and intersect16/occluded16 split a packet into two 8-wide halves
// where the CPU has no 16-wide kernels.
#include <embree3/rtcore.h>

#include "scene/scene.h"

namespace hardline {

inline void disable_lane(RTCRay16& r, int i) {
  r.org_x[i] = 0.0f; r.org_y[i] = 0.0f; r.org_z[i] = 0.0f;
  r.dir_x[i] = 0.0f; r.dir_y[i] = 0.0f; r.dir_z[i] = 1.0f;
  r.tnear[i] = 1.0f; r.tfar[i] = 0.0f;  // an empty interval: no path traces it
  r.time[i] = 0.0f; r.mask[i] = 0u; r.id[i] = unsigned(i); r.flags[i] = 0;
}

inline void disable_lane(RTCRayHit16& rh, int i) {
  disable_lane(rh.ray, i);
  rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
}

// rtcIntersect16 / rtcOccluded16 with the same contract (64-byte aligned valid and packet).
void intersect16(const Scene& scene, const int* valid, RTCIntersectContext* context, RTCRayHit16& rh);
void occluded16(const Scene& scene, const int* valid, RTCIntersectContext* context, RTCRay16& ray);

}  // namespace hardline
