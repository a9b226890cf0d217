#pragma once
// The baseline the paper compares against (§6): regular subsampling, rendering at 1/k of
// the resolution and stretching the result with bilinear interpolation.
#include "common/image.h"

namespace hardline {

// Bilinear upscale of `low` to width x height, pixel centres aligned (edge pixels clamp).
ImageRGBf upscale_bilinear(const ImageRGBf& low, int width, int height);

// The subsampling factor k whose (w/k) x (h/k) rays are closest to `fraction` of w x h.
int subsample_factor(float fraction);

}  // namespace hardline
