#include "reconstruct/subsample.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace hardline {

ImageRGBf upscale_bilinear(const ImageRGBf& low, int width, int height) {
  ImageRGBf out;
  upscale_bilinear(low, width, height, out);
  return out;
}

namespace {

void check_upscale(const ImageRGBf& low, int width, int height) {
  if (low.width <= 0 || low.height <= 0) throw std::invalid_argument("upscale: empty source image");
  if (width <= 0 || height <= 0) throw std::invalid_argument("upscale: empty target size");
}

// Rows into `out` (null: into a row buffer of each task's own, for `on_row` alone), of a
// checked source and size.
void upscale_into(const ImageRGBf& low, int width, int height, float* out, const FinishedRow& on_row) {
  const float sx = float(low.width) / float(width), sy = float(low.height) / float(height);
  // The taps of every column, once (they are the same on every row).
  struct Tap {
    int x0, x1;
    float tx;
  };
  std::vector<Tap> taps(static_cast<size_t>(width));
  for (int x = 0; x < width; ++x) {
    const float fx = std::clamp((float(x) + 0.5f) * sx - 0.5f, 0.0f, float(low.width - 1));
    const int x0 = int(fx);
    taps[size_t(x)] = {x0 * 3, std::min(x0 + 1, low.width - 1) * 3, fx - float(x0)};
  }
  const size_t row_floats = size_t(width) * 3;
  tbb::parallel_for(tbb::blocked_range<int>(0, height, 8), [&](const tbb::blocked_range<int>& rows) {
    const std::unique_ptr<float[]> own(out ? nullptr : new float[row_floats]);  // every float is written below
    for (int y = rows.begin(); y < rows.end(); ++y) {
      const float fy = std::clamp((float(y) + 0.5f) * sy - 0.5f, 0.0f, float(low.height - 1));
      const int y0 = int(fy), y1 = std::min(y0 + 1, low.height - 1);
      const float ty = fy - float(y0);
      const float *r0 = low.pixel(0, y0), *r1 = low.pixel(0, y1);
      float* const row = out ? out + size_t(y) * row_floats : own.get();
      float* o = row;
      for (int x = 0; x < width; ++x, o += 3) {
        const Tap t = taps[size_t(x)];
        const float *a = r0 + t.x0, *b = r0 + t.x1, *c = r1 + t.x0, *d = r1 + t.x1;
        for (int k = 0; k < 3; ++k)
          o[k] = (a[k] * (1 - t.tx) + b[k] * t.tx) * (1 - ty) + (c[k] * (1 - t.tx) + d[k] * t.tx) * ty;
      }
      if (on_row) on_row(y, row);
    }
  });
}

}  // namespace

void upscale_bilinear(const ImageRGBf& low, int width, int height, ImageRGBf& out, const FinishedRow& on_row) {
  check_upscale(low, width, height);  // before `out` is touched
  if (out.width != width || out.height != height) out = ImageRGBf(width, height);
  upscale_into(low, width, height, out.rgb.data(), on_row);
}

void upscale_bilinear_rows(const ImageRGBf& low, int width, int height, const FinishedRow& on_row) {
  check_upscale(low, width, height);
  if (!on_row) throw std::invalid_argument("upscale: rows only, but no row callback");
  upscale_into(low, width, height, nullptr, on_row);
}

SubsampleSize subsample_size(int width, int height, double fraction) {
  if (!(fraction > 0.0) || fraction > 1.0) throw std::invalid_argument("ray fraction must be in (0, 1]");
  const double s = std::sqrt(fraction);
  return {std::clamp(int(std::floor(double(width) * s + 0.5)), 1, width),
          std::clamp(int(std::floor(double(height) * s)), 1, height)};
}

}  // namespace hardline
