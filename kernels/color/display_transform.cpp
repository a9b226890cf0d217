// Scene-linear -> sRGB display through OpenColorIO 2.1, then 8-bit quantization.
#include "color/display_transform.h"

#include "color/baked_codes.h"

#include <algorithm>
#include <cfloat>
#include <cstring>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <limits>
#include <vector>

#include <OpenColorIO/OpenColorIO.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace OCIO = OCIO_NAMESPACE;

namespace hardline {

namespace {

// Rows per task: a few thousand pixels amortise the task overhead and OCIO's per-call setup.
constexpr int kRowsPerTask = 16;

// NaN carries no colour, so it becomes black; +Inf becomes the largest float so the view
// (which clips) decides, and -Inf follows it to the bottom of the range. Branch-free so
// the loop vectorises (it runs on every value of every frame).
inline float sanitize(float v) {
  const float finite = std::min(std::max(v, -FLT_MAX), FLT_MAX);
  return v == v ? finite : 0.0f;
}

// Round-to-nearest into [0,255]. The comparisons send NaN to 0 before the cast, so the
// float->int conversion always sees a value in [0.5, 255.5] and is never undefined.
inline uint8_t quantize(float v) {
  float c = v > 0.0f ? v : 0.0f;
  c = c < 1.0f ? c : 1.0f;
  return static_cast<uint8_t>(static_cast<int>(c * 255.0f + 0.5f));
}

using ConfigLoader = OCIO::ConstConfigRcPtr (*)(const std::string&);

inline uint32_t float_bits(float v) {
  uint32_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}
inline float bits_float(uint32_t b) {
  float v;
  std::memcpy(&v, &b, sizeof v);
  return v;
}

// The display transform and quantisation of one channel, baked: for a monotone curve the
// 8-bit code of v is the number of thresholds t_1..t_255 at or below v, found exactly by
// bisection over float bit patterns. A table over the top 16 bits of v's float pattern
// holds each bin's lowest code and the one threshold inside the bin (if any), so a lookup
// is one load and one compare. Built only when it reproduces OCIO exactly (no crosstalk,
// monotone, at most one threshold per bin); otherwise the exact path runs.
struct BakedChannel {
  static constexpr uint32_t kBins = 1u << 15;  // positive floats: bits >> 16 < 0x8000
  struct Bin {
    float threshold;  // +inf when the code does not change inside the bin
    uint32_t low;
  };
  std::vector<Bin> bins;  // one array, so a lookup touches one cache line

  uint8_t code(float v) const {
    const uint32_t b = float_bits(v);
    if (b >> 31) return uint8_t(bins[0].low);  // negative (and -0): the code of 0, checked at build
    const Bin& bin = bins[b >> 16];
    return uint8_t(bin.low + (v >= bin.threshold ? 1u : 0u));
  }

  // The same table in 4 bytes a bin, for the frame loop: low code << 24 | the threshold's
  // low 16 bits (its top 16 are the bin's), 0x10000 when none. Half the cache footprint of
  // `bins`, and the compare is an integer one (baked_code, color/baked_codes.h).
  std::vector<uint32_t> packed;
  void pack() {
    packed.resize(bins.size());
    for (size_t i = 0; i < bins.size(); ++i) {
      const uint32_t thr = std::isinf(bins[i].threshold) ? 0x10000u : (float_bits(bins[i].threshold) & 0xFFFFu);
      packed[i] = (bins[i].low << 24) | thr;
    }
  }
};

OCIO::ConstConfigRcPtr load_builtin(const std::string& text) {
  std::istringstream in(text);
  return OCIO::Config::CreateFromStream(in);
}

OCIO::ConstConfigRcPtr load_file(const std::string& path) { return OCIO::Config::CreateFromFile(path.c_str()); }

}  // namespace

struct DisplayTransform::Impl {
  std::string source;  // which config, for error messages and description()
  std::string display;
  std::string view;
  OCIO::ConstCPUProcessorRcPtr cpu;
  bool baked = false;
  BakedChannel channel[3];
  const uint32_t* table[3] = {nullptr, nullptr, nullptr};  // packed, shared when channels agree

  uint8_t exact_code(float v, int c) const {
    float rgb[3] = {v, v, v};
    cpu->applyRGB(rgb);
    return quantize(rgb[c]);
  }

  // See BakedChannel. Leaves `baked` false when the shortcut would not be exact.
  void bake(bool crosstalk) {
    if (crosstalk) return;
    for (int c = 0; c < 3; ++c) {
      BakedChannel& ch = channel[c];
      // thresholds[k]: the smallest non-negative float whose code is >= k + 1.
      std::vector<uint32_t> thresholds;
      const uint32_t top = float_bits(FLT_MAX);
      if (exact_code(0.0f, c) != 0 || exact_code(FLT_MAX, c) != 255 || exact_code(-FLT_MAX, c) != 0 ||
          exact_code(-1e-30f, c) != 0)
        return;
      for (int k = 1; k <= 255; ++k) {
        uint32_t lo = 0, hi = top;  // code(lo) < k <= code(hi)
        while (hi - lo > 1) {
          const uint32_t mid = lo + (hi - lo) / 2;
          (exact_code(bits_float(mid), c) >= k ? hi : lo) = mid;
        }
        if (!thresholds.empty() && hi < thresholds.back()) return;  // not monotone
        thresholds.push_back(hi);
      }
      ch.bins.assign(BakedChannel::kBins, {std::numeric_limits<float>::infinity(), 0});
      size_t next = 0;  // thresholds below the current bin
      for (uint32_t bin = 0; bin < BakedChannel::kBins; ++bin) {
        const uint32_t first = bin << 16, last = first | 0xffffu;
        while (next < thresholds.size() && thresholds[next] <= first) ++next;
        ch.bins[bin].low = uint32_t(next);
        size_t inside = next;
        while (inside < thresholds.size() && thresholds[inside] <= last) ++inside;
        if (inside - next > 1) return;  // two codes change within one bin
        if (inside - next == 1) ch.bins[bin].threshold = bits_float(thresholds[next]);
      }
    }
    // Spot check against the exact path on values across the whole range.
    for (uint32_t i = 0; i < 4096; ++i) {
      const float v = bits_float(i * 0x9E3779B1u % 0x7F800000u);
      for (int c = 0; c < 3; ++c)
        if (channel[c].code(v) != exact_code(v, c)) return;
    }
    for (int c = 0; c < 3; ++c) {
      channel[c].pack();
      table[c] = channel[c].packed.data();
      for (int d = 0; d < c; ++d)  // an sRGB-like view has one curve: one table in cache, not three
        if (channel[d].packed == channel[c].packed) table[c] = table[d];
    }
    baked = true;
  }

  Impl(ConfigLoader load, const std::string& arg, std::string source_name) : source(std::move(source_name)) {
    try {
      OCIO::ConstConfigRcPtr config = load(arg);
      config->validate();
      display = config->getDefaultDisplay();
      view = config->getDefaultView(display.c_str());
      if (display.empty() || view.empty()) throw OCIO::Exception("the config defines no default display/view");

      auto dvt = OCIO::DisplayViewTransform::Create();
      dvt->setSrc(OCIO::ROLE_SCENE_LINEAR);
      dvt->setDisplay(display.c_str());
      dvt->setView(view.c_str());
      OCIO::ConstProcessorRcPtr processor = config->getProcessor(dvt);
      // Exact pow() (OPTIMIZATION_FAST_LOG_EXP_POW measured no faster in Debian's 2.1 build).
      cpu = processor->getDefaultCPUProcessor();
      bake(processor->hasChannelCrosstalk());
    } catch (const OCIO::Exception& e) {
      throw std::runtime_error("OpenColorIO: " + source + " is unusable: " + e.what());
    }
  }
};

DisplayTransform::DisplayTransform()
    : impl_(std::make_unique<Impl>(load_builtin, builtin_ocio_config(), "built-in config kernels/color/hardline.ocio")) {}

DisplayTransform::DisplayTransform(const std::string& config_path)
    : impl_(std::make_unique<Impl>(load_file, config_path, "config '" + config_path + "'")) {}

DisplayTransform::~DisplayTransform() = default;
DisplayTransform::DisplayTransform(DisplayTransform&&) noexcept = default;
DisplayTransform& DisplayTransform::operator=(DisplayTransform&&) noexcept = default;

ImageRGB8 DisplayTransform::to_display(const ImageRGBf& linear) const {
  if (linear.width < 0 || linear.height < 0 ||
      linear.rgb.size() != size_t(linear.width) * size_t(linear.height) * 3)
    throw std::invalid_argument("to_display: buffer holds " + std::to_string(linear.rgb.size()) +
                                " floats, expected " + std::to_string(linear.width) + "x" +
                                std::to_string(linear.height) + "x3");
  ImageRGB8 out(linear.width, linear.height);
  if (out.rgb.empty()) return out;

  auto process_rows = [&](int y0, int y1) {
    const size_t row_floats = size_t(linear.width) * 3;
    to_display_rows(linear.rgb.data() + size_t(y0) * row_floats, linear.width, y1 - y0,
                    out.rgb.data() + size_t(y0) * row_floats);
  };

  if (linear.height <= kRowsPerTask) {
    process_rows(0, linear.height);
  } else {
    tbb::parallel_for(tbb::blocked_range<int>(0, linear.height, kRowsPerTask),
                      [&](const tbb::blocked_range<int>& r) { process_rows(r.begin(), r.end()); });
  }
  return out;
}

void DisplayTransform::to_display_rows(const float* src, int width, int rows, uint8_t* dst) const {
  const size_t n = size_t(std::max(0, rows)) * size_t(std::max(0, width)) * 3;
  if (n == 0) return;
  if (impl_->baked && impl_->table[0] == impl_->table[1] && impl_->table[1] == impl_->table[2]) {
    baked_codes(impl_->table[0], src, dst, n);  // one curve for all three channels (sRGB)
    return;
  }
  if (impl_->baked) {
    // Table pointers in locals: the uint8_t stores may alias anything, so members would be
    // reloaded after every byte written.
    const uint32_t* const table[3] = {impl_->table[0], impl_->table[1], impl_->table[2]};
    for (size_t i = 0; i < n; i += 3)
      for (int c = 0; c < 3; ++c) dst[i + size_t(c)] = baked_code(table[c], src[i + size_t(c)]);
    return;
  }
  // OCIO applies in place and the input is const: a copy of the rows.
  std::vector<float> block(src, src + n);
  for (float& v : block) v = sanitize(v);
  try {
    OCIO::PackedImageDesc desc(block.data(), width, rows, 3);
    impl_->cpu->apply(desc);
  } catch (const OCIO::Exception& e) {
    throw std::runtime_error("OpenColorIO apply failed (" + impl_->source + "): " + e.what());
  }
  for (size_t i = 0; i < block.size(); ++i) dst[i] = quantize(block[i]);
}

void DisplayTransform::to_display_row_known(const float* linear, int width, const uint8_t* mask, uint8_t value,
                                            const float known[3], uint8_t* out) const {
  if (width <= 0) return;
  uint8_t code[3];
  to_display_rows(known, 1, 1, code);
  // 48 bytes: 16 pixels of the code, a whole number of 16-byte stores.
  uint8_t pattern[48];
  for (int i = 0; i < 48; ++i) pattern[i] = code[i % 3];
  const uint64_t all = 0x0101010101010101ull * value;
  int x = 0;
  while (x < width) {
    int end = x;  // the run of known pixels from x
    for (uint64_t w; end + 8 <= width && (std::memcpy(&w, mask + end, 8), w == all);) end += 8;
    while (end < width && mask[end] == value) ++end;
    for (int p = x; p < end; p += 16) std::memcpy(out + size_t(p) * 3, pattern, size_t(std::min(16, end - p)) * 3);
    x = end;
    while (end < width && mask[end] != value) ++end;  // the run to transform
    if (end > x) to_display_rows(linear + size_t(x) * 3, end - x, 1, out + size_t(x) * 3);
    x = end;
  }
}

void DisplayTransform::apply(float rgb[3]) const {
  for (int c = 0; c < 3; ++c) rgb[c] = sanitize(rgb[c]);
  try {
    impl_->cpu->applyRGB(rgb);
  } catch (const OCIO::Exception& e) {
    throw std::runtime_error("OpenColorIO apply failed (" + impl_->source + "): " + e.what());
  }
}

bool DisplayTransform::baked() const { return impl_->baked; }

std::string DisplayTransform::description() const {
  return std::string(OCIO::ROLE_SCENE_LINEAR) + " -> " + impl_->display + " / " + impl_->view + " (OCIO " +
         OCIO::GetVersion() + ", " + impl_->source + (impl_->baked ? ", baked per-channel table" : "") + ")";
}

}  // namespace hardline
