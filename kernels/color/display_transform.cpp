// Scene-linear -> sRGB display through OpenColorIO 2.1, then 8-bit quantization.
#include "color/display_transform.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>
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

  const size_t row_floats = size_t(linear.width) * 3;
  // Each task works on its own copy of a row block: OCIO applies in place, the input is const.
  auto process_rows = [&](int y0, int y1) {
    std::vector<float> block(linear.rgb.begin() + std::ptrdiff_t(y0 * row_floats),
                             linear.rgb.begin() + std::ptrdiff_t(y1 * row_floats));
    for (float& v : block) v = sanitize(v);
    try {
      OCIO::PackedImageDesc desc(block.data(), linear.width, y1 - y0, 3);
      impl_->cpu->apply(desc);
    } catch (const OCIO::Exception& e) {
      throw std::runtime_error("OpenColorIO apply failed (" + impl_->source + "): " + e.what());
    }
    uint8_t* dst = out.rgb.data() + y0 * row_floats;
    for (size_t i = 0; i < block.size(); ++i) dst[i] = quantize(block[i]);
  };

  if (linear.height <= kRowsPerTask) {
    process_rows(0, linear.height);
  } else {
    tbb::parallel_for(tbb::blocked_range<int>(0, linear.height, kRowsPerTask),
                      [&](const tbb::blocked_range<int>& r) { process_rows(r.begin(), r.end()); });
  }
  return out;
}

void DisplayTransform::apply(float rgb[3]) const {
  for (int c = 0; c < 3; ++c) rgb[c] = sanitize(rgb[c]);
  try {
    impl_->cpu->applyRGB(rgb);
  } catch (const OCIO::Exception& e) {
    throw std::runtime_error("OpenColorIO apply failed (" + impl_->source + "): " + e.what());
  }
}

std::string DisplayTransform::description() const {
  return std::string(OCIO::ROLE_SCENE_LINEAR) + " -> " + impl_->display + " / " + impl_->view + " (OCIO " +
         OCIO::GetVersion() + ", " + impl_->source + ")";
}

}  // namespace hardline
