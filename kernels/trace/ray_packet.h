#pragma once
// Inactive lanes of a 16-wide Embree packet. Embree traces 16-wide packets natively only on
// AVX-512; elsewhere (AVX2) rtcIntersect16 and rtcOccluded16 go through its ray-stream
// path, which ignores the valid mask and skips a lane only when tnear > tfar. A lane that is
// off in `valid` must therefore also be inert, or its stale contents are traced (wasted
// work) or trip Embree's ray checks.
#include <embree3/rtcore.h>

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

}  // namespace hardline
