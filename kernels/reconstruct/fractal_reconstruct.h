#pragma once
// Reconstruction on the fractal pattern (paper §4.4): every untraced pixel is interpolated
// bilinearly in the finest square, or rotated-bilinearly in the finest diamond, of the
// pattern whose four anchors are known; anchors that finer samples need but that were not
// traced are first filled from the coarser level (an even mix of four). An affine image is
// reconstructed exactly from any sample set that holds every level-0 pixel of the frame
// (background counts as known).
#include <cstddef>
#include <memory>

#include "common/image.h"
#include "reconstruct/sample_set.h"

namespace hardline {

struct ReconstructStats {
  size_t interpolated = 0;     // pixels that got an interpolated value
  size_t anchors_filled = 0;   // untraced anchors filled from coarser levels
  size_t base_missing = 0;     // level-0 pixels that were missing (a lattice cut short):
                               // filled from the lattice's coarser points (bilinear), else
                               // from their level-0 neighbours
};

// A reusable workspace: keeps its flag grid and row buffers between frames, so a session
// that reconstructs frame after frame allocates nothing after the first. Not thread-safe:
// one reconstruction at a time per object (it parallelises inside).
class FractalReconstructor {
 public:
  FractalReconstructor();
  ~FractalReconstructor();
  FractalReconstructor(FractalReconstructor&&) noexcept;
  FractalReconstructor& operator=(FractalReconstructor&&) noexcept;

  // Writes the full frame to `out` (resized if needed). Traced and background pixels are
  // copied unchanged. `on_row`, if set, sees each finished row (common/image.h).
  ReconstructStats reconstruct(const SampleSet& samples, ImageRGBf& out, const FinishedRow& on_row = {});
  // Only hands each finished row to `on_row`: no frame is written. A view that only shows
  // its display codes saves the float frame's 12 bytes a pixel of memory traffic.
  // `skip_background`: the sweep leaves out the background farther than 16 pixels from any
  // other pixel (most of a mesh frame), so the rows `on_row` sees hold unspecified values at
  // Background pixels; every other pixel is as without it. For a consumer that knows the
  // background's colour (SampleSet::background) and reads only the other pixels.
  ReconstructStats reconstruct_rows(const SampleSet& samples, const FinishedRow& on_row, bool skip_background = false);

  // At most this many row strips reconstructed in parallel (0: chosen from the thread
  // count). The result does not depend on it; for tests and benchmarks.
  void set_max_chunks(int n);

  struct Impl;

 private:
  // out: null for rows only
  ReconstructStats reconstruct_into(const SampleSet& samples, float* out, const FinishedRow& on_row, bool skip_background);
  std::unique_ptr<Impl> impl_;
};

// Writes the full frame to `out` (resized if needed). Traced and background pixels are
// copied unchanged. Uses a per-thread FractalReconstructor.
ReconstructStats reconstruct_fractal(const SampleSet& samples, ImageRGBf& out, const FinishedRow& on_row = {});
// The same rows, each only handed to `on_row` (FractalReconstructor::reconstruct_rows).
ReconstructStats reconstruct_fractal_rows(const SampleSet& samples, const FinishedRow& on_row,
                                          bool skip_background = false);

}  // namespace hardline
