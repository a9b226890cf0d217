#pragma once
// The baseline the paper compares against (§6): regular subsampling, rendering at 1/k of
// the resolution and stretching the result with bilinear interpolation.
#include "common/image.h"

namespace hardline {

// Bilinear upscale of `low` to width x height, pixel centres aligned (edge pixels clamp).
ImageRGBf upscale_bilinear(const ImageRGBf& low, int width, int height);
// The same into `out` (its storage reused when it has the size), each row shown to `on_row`
// as it is finished: what a stream's baseline frame does, as the adaptive one does with
// its reconstruction, so both pay the display transform the same way.
void upscale_bilinear(const ImageRGBf& low, int width, int height, ImageRGBf& out, const FinishedRow& on_row = {});
// The same rows, each only handed to `on_row`: no frame is written, as a colour view's
// adaptive reconstruction writes none (reconstruct_fractal_rows).
void upscale_bilinear_rows(const ImageRGBf& low, int width, int height, const FinishedRow& on_row);

struct SubsampleSize {
  int width, height;
};
// The low-resolution frame, same aspect, whose pixel count is `fraction` of width x height
// (rounded, never above the budget by more than a row): the paper's 1/k with a real k, so
// the baseline gets the same ray budget as the adaptive frame.
SubsampleSize subsample_size(int width, int height, double fraction);

}  // namespace hardline
