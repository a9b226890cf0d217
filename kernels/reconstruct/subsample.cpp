#include "reconstruct/subsample.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <tbb/parallel_for.h>

namespace hardline {

ImageRGBf upscale_bilinear(const ImageRGBf& low, int width, int height) {
  if (low.width <= 0 || low.height <= 0) throw std::invalid_argument("upscale: empty source image");
  ImageRGBf out(width, height);
  const float sx = float(low.width) / float(width), sy = float(low.height) / float(height);
  tbb::parallel_for(0, height, [&](int y) {
    const float fy = std::clamp((float(y) + 0.5f) * sy - 0.5f, 0.0f, float(low.height - 1));
    const int y0 = int(fy), y1 = std::min(y0 + 1, low.height - 1);
    const float ty = fy - float(y0);
    for (int x = 0; x < width; ++x) {
      const float fx = std::clamp((float(x) + 0.5f) * sx - 0.5f, 0.0f, float(low.width - 1));
      const int x0 = int(fx), x1 = std::min(x0 + 1, low.width - 1);
      const float tx = fx - float(x0);
      const float *a = low.pixel(x0, y0), *b = low.pixel(x1, y0), *c = low.pixel(x0, y1), *d = low.pixel(x1, y1);
      float* o = out.pixel(x, y);
      for (int k = 0; k < 3; ++k) o[k] = (a[k] * (1 - tx) + b[k] * tx) * (1 - ty) + (c[k] * (1 - tx) + d[k] * tx) * ty;
    }
  });
  return out;
}

SubsampleSize subsample_size(int width, int height, double fraction) {
  if (!(fraction > 0.0) || fraction > 1.0) throw std::invalid_argument("ray fraction must be in (0, 1]");
  const double s = std::sqrt(fraction);
  return {std::clamp(int(std::floor(double(width) * s + 0.5)), 1, width),
          std::clamp(int(std::floor(double(height) * s)), 1, height)};
}

}  // namespace hardline
