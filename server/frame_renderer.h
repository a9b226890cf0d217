#pragma once
// The one seam between the service (HTTP, WebSocket sessions) and the engine: a frame is
// asked for with a ServiceRequest and comes back encoded, with its stats. The networking
// calls nothing else of the engine per frame. DeadlineFrameRenderer (frame_renderer.cpp)
// implements it on the deadline scheduler (kernels/schedule).
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "features/view_independent.h"
#include "protocol/frame.h"
#include "protocol/messages.h"
#include "scene/scene.h"
#include "trace/camera.h"

namespace hardline {

// A scene as the server keeps it: the BVH and, once built, the view-independent lines.
struct ResidentScene {
  std::string name;
  std::shared_ptr<const Scene> scene;
  std::shared_ptr<const FeatureCache> features;  // null until built (adaptive falls back to pattern)
};

enum class FrameMode {
  Deadline,  // a moving camera: on time first, quality second
  Refine,    // a still camera, pass > 0: better than the last pass, no deadline
  Full,      // every pixel, no deadline (stills without a deadline, the last refinement pass)
};

struct ServiceRequest {
  std::shared_ptr<const ResidentScene> scene;
  Camera camera;
  int width = 0;
  int height = 0;
  double deadline_ms = 0.0;  // 0: none
  int64_t arrival_ns = 0;    // when the frame was asked for (steady clock); the deadline counts from it. 0: now
  FrameMode mode = FrameMode::Deadline;
  uint32_t pass = 0;         // refinement pass since the camera last changed
  protocol::RenderSettings settings;  // mode, alpha, features, view, shading, encoding, ...
  // A still's: what its answer needs after the frame to reach the client (StillDelivery),
  // which the frame leaves free before its deadline.
  double delivery_ms = 0.0;
};

struct ServiceFrameStats {
  double frame_ms = 0.0;    // render + display + encode
  double trace_ms = 0.0;
  // The display transform and the encoding together: what the frame header and the
  // X-Hardline-Encode-Ms header call encode ms (FrameStats::encode_ms is the encoding alone).
  double display_encode_ms = 0.0;
  double traced_share = 0.0;
  uint64_t rays = 0;
  std::string mode;         // the sampling mode used ("full", "adaptive", ...)
  bool converged = false;   // every pixel traced: nothing left to refine
};

struct ServiceFrame {
  std::vector<uint8_t> bytes;  // JPEG or PNG
  protocol::Encoding encoding = protocol::Encoding::Jpeg;
  int width = 0;
  int height = 0;
  ServiceFrameStats stats;
};

// What a renderer keeps per session between frames (the ray budget it has learnt, ...).
// Opaque to the networking; a renderer may subclass it.
struct SessionState {
  virtual ~SessionState() = default;
  double ray_fraction = 0.0;  // 0: not yet chosen
  double refine_fraction = 0.0;
};

// A deadline shorter than the least a frame of the view can take (the coarsest plan, a quarter
// of the base lattice in the coarse look, the post-trace work for its encoding): refused up
// front, never answered late.
class DeadlineTooShort : public std::runtime_error {
 public:
  DeadlineTooShort(double least_deadline_ms, const std::string& what)
      : std::runtime_error(what), least_deadline_ms_(least_deadline_ms) {}
  double least_deadline_ms() const { return least_deadline_ms_; }

 private:
  double least_deadline_ms_;
};

// A still the machine cannot fit before its deadline behind the stills already waiting
// (earliest due first): refused at once, to be retried, instead of answered late.
class StillsBusy : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class FrameRenderer {
 public:
  virtual ~FrameRenderer() = default;
  virtual std::unique_ptr<SessionState> new_session_state() { return std::make_unique<SessionState>(); }
  // Admission control at hello: a reason to refuse the session, or nothing to admit it.
  // An admitted session's share is released when its state is destroyed.
  // `settings`: the look and mode asked for (a full-quality mode or more AO costs more).
  virtual std::optional<std::string> admit(SessionState& state, const ResidentScene& scene, int width, int height,
                                           double fps, double deadline_ms, const protocol::RenderSettings& settings) {
    return std::nullopt;
  }
  // Measures this machine's costs on a resident scene (a frame size viewers typically ask
  // for), so admission control starts from numbers rather than defaults: the scene's own
  // for its sessions, the first one measured for scenes not measured yet. Returns what it
  // measured in a line for the operator's log (empty: nothing).
  virtual std::string calibrate(const ResidentScene& scene, int width, int height) { return {}; }
  // Once per session before its first frame, off the frame clock: calibration and warm-up.
  virtual void prepare(const ServiceRequest& request, SessionState& state) {}
  // Called from several session threads at once. Throws std::exception on engine failure
  // (the caller reports it and keeps running).
  virtual ServiceFrame render(const ServiceRequest& request, SessionState& state) = 0;
  // A still (POST /api/render): one frame of its own view, due at request.arrival_ns +
  // deadline. Renders on a warm session the renderer keeps for the scene, size and look,
  // which starts from the costs its frames and its sessions' frames taught it, so a still is
  // planned with what the process knows. Throws DeadlineTooShort for a deadline no frame of
  // the view can meet, StillsBusy for one the stills queued before it leave no room for.
  virtual ServiceFrame render_still(const ServiceRequest& request) {
    auto state = new_session_state();
    return render(request, *state);
  }
  // Off any clock (start-up): measures what stills of `scene` at width x height cost in each
  // encoding and keeps a warm session for them. Returns a line for the operator's log.
  virtual std::string warm_stills(std::shared_ptr<const ResidentScene> scene, int width, int height) { return {}; }
};

// The deadline renderer (kernels/schedule): one FrameSession per viewer (hard per-frame
// budget, progressive refinement of a still camera), all frames through one
// earliest-due-first scheduler, sessions admitted against a cost model measured on this
// machine at start-up and kept current from the frames rendered.
struct RendererOptions {
  double max_load = 0.4;      // the share of the machine admission hands out (CostModel::utilization)
  bool sample_reuse = false;  // streams start each new view from the last view's samples
  // The memory idle warm still sessions may keep (serve --still-memory-mb), by
  // kStillSessionBytesPerPixel: more keeps every look's stills warm, fewer starts some cold.
  size_t still_memory_bytes = size_t(2048) << 20;
};
// What an idle still session is reckoned to hold per frame pixel (samples, queue, feature
// buffer, encoder buffers): over what the server's resident size grows by per session.
constexpr size_t kStillSessionBytesPerPixel = 26;
std::unique_ptr<FrameRenderer> make_default_renderer(const RendererOptions& options = {});

// The engine camera for a protocol camera (orbit around the scene's bounds). Throws
// CameraError for a camera the engine refuses.
Camera to_engine_camera(const protocol::CameraSpec& spec, const Scene& scene);

}  // namespace hardline
