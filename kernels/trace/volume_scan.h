#pragma once
// The march's search for its next step with opacity, eight grid samples at a time (AVX2
// gathers). Inside occupied bricks most steps through a CT scan are still clear; testing
// them one at a time was most of a ray's cost. The scan reads the same samples and applies
// the same clear-step test as the scalar march (VolumeStyle::clear_segment), so the steps
// it passes over are exactly the ones the scalar march would pass over.
#include <cstdint>

#include <glm/vec3.hpp>

namespace hardline {

struct StepScanInput {
  const float* values = nullptr;           // VolumeData::values
  glm::ivec3 dims{0};                      // VolumeData::dims
  const uint64_t* clear_blocks = nullptr;  // VolumeOccupancy::clear_blocks; null: no block test
  glm::ivec3 step_blocks{0};               // VolumeData::step_blocks
  const int* next_opaque_bin = nullptr;    // VolumeStyle::next_opaque_bins()
  float tf_lo = 0.0f, inv_range = 1.0f;    // value -> transfer-function coordinate
  glm::vec3 o{0.0f}, d{0.0f};              // the ray in local index space
  float g0 = 0.0f, dt = 1.0f;              // grid sample k sits at t = g0 + (k + 0.5) dt
};

struct StepScan {
  int lane = 0;              // the first of the n samples whose step has opacity; n if none
  int taken = 0;             // samples read (0 when all n lie in clear blocks)
  float front = 0.0f;        // at `lane` < n: the values its step runs between
  float back = 0.0f;
  float last = 0.0f;         // at lane == n: the last sample's value, the next step's front,
  bool last_known = false;   // when it was read
};

bool step_scan_available();  // AVX2 on this CPU

// Scans samples kf .. kf + n - 1 (n in [1, 8]), all inside the sample box's extent of the
// ray. `front` is the value at sample kf - 1 when `have_front`; otherwise it is read at
// sample kf's position less one step, as the scalar march does after a skip.
StepScan scan_steps_avx2(const StepScanInput& in, float kf, int n, float front, bool have_front);

}  // namespace hardline
