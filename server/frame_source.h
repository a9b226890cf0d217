#pragma once
// The one seam between the service (HTTP, WebSocket sessions) and the engine: a frame is
// asked for with a FrameRequest and comes back encoded, with its stats. The networking
// calls nothing else of the engine per frame, so the deadline scheduler (kernels/schedule)
// replaces DefaultFrameRenderer without touching the sessions or the server.
#include <cstdint>
#include <memory>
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

struct FrameRequest {
  std::shared_ptr<const ResidentScene> scene;
  Camera camera;
  int width = 0;
  int height = 0;
  double deadline_ms = 0.0;  // 0: none
  FrameMode mode = FrameMode::Deadline;
  uint32_t pass = 0;         // refinement pass since the camera last changed
  protocol::RenderSettings settings;  // mode, alpha, features, view, shading, encoding, ...
};

struct FrameStats {
  double frame_ms = 0.0;    // render + display + encode
  double trace_ms = 0.0;
  double encode_ms = 0.0;   // display transform + encoding
  double traced_share = 0.0;
  uint64_t rays = 0;
  std::string mode;         // the sampling mode used ("full", "adaptive", ...)
  bool converged = false;   // every pixel traced: nothing left to refine
};

struct RenderedFrame {
  std::vector<uint8_t> bytes;  // JPEG or PNG
  protocol::Encoding encoding = protocol::Encoding::Jpeg;
  int width = 0;
  int height = 0;
  FrameStats stats;
};

// What a renderer keeps per session between frames (the ray budget it has learnt, ...).
// Opaque to the networking; a renderer may subclass it.
struct SessionState {
  virtual ~SessionState() = default;
  double ray_fraction = 0.0;  // 0: not yet chosen
  double refine_fraction = 0.0;
};

class FrameRenderer {
 public:
  virtual ~FrameRenderer() = default;
  virtual std::unique_ptr<SessionState> new_session_state() { return std::make_unique<SessionState>(); }
  // Called from several session threads at once. Throws std::exception on engine failure
  // (the caller reports it and keeps running).
  virtual RenderedFrame render(const FrameRequest& request, SessionState& state) = 0;
};

// Full frames and render_adaptive with a ray fraction chosen from a cost model learnt
// from recent frames, so a frame fits its deadline (until the deadline scheduler lands).
std::unique_ptr<FrameRenderer> make_default_renderer();

// The engine camera for a protocol camera (orbit around the scene's bounds). Throws
// CameraError for a camera the engine refuses.
Camera to_engine_camera(const protocol::CameraSpec& spec, const Scene& scene);

}  // namespace hardline
