// DefaultFrameRenderer: render_adaptive with a ray fraction from a cost model, display
// transform, encoding. Replaced by the deadline scheduler later (frame_source.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>

#include "color/display_transform.h"
#include "featurebuf/feature_buffer.h"
#include "frame_source.h"
#include "image/encode.h"
#include "schedule/adaptive_frame.h"
#include "trace/shading.h"
#include "trace/trace_context.h"

namespace hardline {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Frame time ~ pixels * (fixed + fraction * traced), per scene, shading and mode; learnt
// from every frame (so it includes the contention of concurrent sessions).
struct Cost {
  double fixed_ns_per_px = -1.0;
  double trace_ns_per_traced_px = -1.0;
};

class DefaultFrameRenderer final : public FrameRenderer {
 public:
  RenderedFrame render(const FrameRequest& req, SessionState& state) override {
    const auto t0 = std::chrono::steady_clock::now();
    const protocol::RenderSettings& s = req.settings;
    ShadingSettings shading = shading_preset(parse_shading_preset(s.shading.value_or("fast")));
    if (s.ao_samples) shading.ao_samples = *s.ao_samples;

    AdaptiveSettings a;
    a.mode = parse_sampling_mode(s.mode.value_or("adaptive"));
    if (a.mode == SamplingMode::Adaptive && !req.scene->features) a.mode = SamplingMode::Pattern;
    if (s.alpha) {
      const auto& v = *s.alpha;
      a.alpha = PriorityMap{float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4]), float(v[5])};
    }
    if (s.features) {
      static const char* names[] = {"contours", "silhouettes", "suggestive", "highlights", "ridges", "valleys"};
      for (int i = 0; i < kFeatureTypeCount; ++i)
        if (auto it = s.features->find(names[i]); it != s.features->end()) a.features.p[size_t(i)] = float(it->second);
    }
    const double pixels = double(req.width) * double(req.height);
    const std::string key = req.scene->name + "|" + to_string(shading.preset) + "|" + to_string(a.mode);

    double fraction = 1.0;
    if (req.mode == FrameMode::Full) {
      a.mode = SamplingMode::Full;
    } else if (a.mode != SamplingMode::Full) {
      if (req.mode == FrameMode::Refine) {
        // Each pass of a still camera doubles the budget; the last one is the full frame.
        fraction = std::min(1.0, 2.0 * std::max(state.refine_fraction, state.ray_fraction));
        state.refine_fraction = fraction;
      } else if (s.ray_fraction) {
        fraction = *s.ray_fraction;
      } else if (req.deadline_ms > 0.0) {
        fraction = choose_fraction(key, pixels, req.deadline_ms);
      } else {
        fraction = 0.1;
      }
      if (req.mode != FrameMode::Refine) {
        state.ray_fraction = fraction;
        state.refine_fraction = 0.0;
      }
      // Near the whole frame, tracing every pixel in coherent packets is the cheaper way.
      if (fraction >= 0.75) a.mode = SamplingMode::Full;
    }
    a.ray_fraction = float(std::clamp(fraction, 1e-4, 1.0));

    const TraceContext ctx(*req.scene->scene, req.camera, shading, req.width, req.height);
    AdaptiveFrame f = render_adaptive(ctx, req.camera, req.scene->features.get(), a);
    const double render_ms = ms_since(t0);

    const auto t_enc = std::chrono::steady_clock::now();
    ImageRGB8 shown;
    const std::string view = s.view.value_or("color");
    if (view == "mask" && a.mode != SamplingMode::Full && a.mode != SamplingMode::Subsample)
      shown = traced_mask_image(f.samples);
    else if (view == "featurebuf" && f.featurebuf.width > 0)
      shown = feature_buffer_image(f.featurebuf);
    else
      shown = display().to_display(f.image);
    RenderedFrame out;
    out.encoding = s.encoding.value_or(protocol::Encoding::Jpeg);
    out.bytes = out.encoding == protocol::Encoding::Png ? encode_png(shown) : encode_jpeg(shown, s.jpeg_quality.value_or(85));
    out.width = req.width;
    out.height = req.height;
    out.stats.encode_ms = ms_since(t_enc);
    out.stats.trace_ms = f.trace_ms;
    out.stats.frame_ms = ms_since(t0);
    out.stats.traced_share = pixels > 0 ? double(f.pixels_traced) / pixels : 0.0;
    out.stats.rays = f.rays.total();
    out.stats.mode = to_string(a.mode);
    out.stats.converged = a.mode == SamplingMode::Full;
    if (a.mode != SamplingMode::Full) learn(key, pixels, double(f.pixels_traced), render_ms - f.trace_ms + out.stats.encode_ms, f.trace_ms);
    return out;
  }

 private:
  static const DisplayTransform& display() {
    thread_local DisplayTransform transform;  // OCIO processors per thread: no sharing questions
    return transform;
  }

  double choose_fraction(const std::string& key, double pixels, double deadline_ms) {
    Cost c;
    {
      std::lock_guard lock(mutex_);
      if (auto it = costs_.find(key); it != costs_.end()) c = it->second;
    }
    if (c.fixed_ns_per_px < 0.0) return 0.05;  // nothing learnt yet: a cautious first frame
    const double target_ms = 0.7 * deadline_ms;  // headroom for the socket and the noise
    const double fixed_ms = c.fixed_ns_per_px * pixels * 1e-6;
    const double per_fraction_ms = std::max(1e-9, c.trace_ns_per_traced_px * pixels * 1e-6);
    return std::clamp((target_ms - fixed_ms) / per_fraction_ms, 0.005, 1.0);
  }

  void learn(const std::string& key, double pixels, double traced, double fixed_ms, double trace_ms) {
    if (pixels <= 0.0 || traced <= 0.0) return;
    const double fixed = std::max(0.0, fixed_ms) * 1e6 / pixels;
    const double trace = std::max(0.0, trace_ms) * 1e6 / traced;
    std::lock_guard lock(mutex_);
    Cost& c = costs_[key];
    constexpr double k = 0.3;
    c.fixed_ns_per_px = c.fixed_ns_per_px < 0.0 ? fixed : (1 - k) * c.fixed_ns_per_px + k * fixed;
    c.trace_ns_per_traced_px = c.trace_ns_per_traced_px < 0.0 ? trace : (1 - k) * c.trace_ns_per_traced_px + k * trace;
  }

  std::mutex mutex_;
  std::map<std::string, Cost> costs_;
};

}  // namespace

std::unique_ptr<FrameRenderer> make_default_renderer() { return std::make_unique<DefaultFrameRenderer>(); }

Camera to_engine_camera(const protocol::CameraSpec& spec, const Scene& scene) {
  Camera camera;
  if (const auto* o = std::get_if<protocol::OrbitCamera>(&spec)) {
    camera = orbit_camera(scene.bounds(), Orbit{float(o->azimuth), float(o->elevation), float(o->distance)},
                          float(o->fov));
  } else {
    const auto& l = std::get<protocol::LookAtCamera>(spec);
    camera.eye = glm::vec3(float(l.eye[0]), float(l.eye[1]), float(l.eye[2]));
    camera.target = glm::vec3(float(l.target[0]), float(l.target[1]), float(l.target[2]));
    camera.up = glm::vec3(float(l.up[0]), float(l.up[1]), float(l.up[2]));
    camera.vfov_deg = float(l.fov);
  }
  validate_camera(camera);
  return camera;
}

}  // namespace hardline
