#pragma once
// JSON control messages (PROTOCOL.md "Session messages", "HTTP endpoints"): parsed and
// validated into plain structs, or a ProtocolError with its code. Serialisation is the
// inverse: parse(to_json(m)) == m for every valid message (the golden vectors check it).
#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "protocol/errors.h"
#include "protocol/frame.h"

namespace hardline::protocol {

// Caps the server enforces and announces in `welcome` (PROTOCOL.md "Limits").
struct Limits {
  int max_width = 4096;
  int max_height = 4096;
  size_t max_message_bytes = 64 * 1024;  // one JSON control message / HTTP JSON body
  double min_fps = 1.0;
  double max_fps = 240.0;
  double min_deadline_ms = 1.0;
  double max_deadline_ms = 60'000.0;
  bool operator==(const Limits&) const = default;
};

// The camera: the orbit form (around the scene's bounding-box centre; distance in bounding
// radii) or the look-at form (world units). Angles in degrees.
struct OrbitCamera {
  double azimuth = 30.0;
  double elevation = 20.0;
  double distance = 2.5;
  double fov = 40.0;
  bool operator==(const OrbitCamera&) const = default;
};
struct LookAtCamera {
  std::array<double, 3> eye{0, 0, 5};
  std::array<double, 3> target{0, 0, 0};
  std::array<double, 3> up{0, 1, 0};
  double fov = 40.0;
  bool operator==(const LookAtCamera&) const = default;
};
using CameraSpec = std::variant<OrbitCamera, LookAtCamera>;

// A volume's 1D transfer function: a preset, or piecewise-linear points over the volume's
// normalised value range, each [value, r, g, b, opacity], values strictly increasing.
struct TransferFunctionSpec {
  std::optional<std::string> preset;             // one of kTransferFunctionPresets, or:
  std::string name = "custom";
  std::vector<std::array<double, 5>> points;
  bool operator==(const TransferFunctionSpec&) const = default;
};

// Knobs a session (or a still) may set; absent fields keep their value.
inline constexpr std::array<const char*, 4> kModes{{"full", "adaptive", "pattern", "subsample"}};
inline constexpr std::array<const char*, 3> kViews{{"color", "mask", "featurebuf"}};
inline constexpr std::array<const char*, 3> kShadings{{"scivis", "fast", "primary"}};
inline constexpr std::array<const char*, 3> kTransferFunctionPresets{{"ct-bone", "ct-skin", "ct-soft-tissue"}};
inline constexpr size_t kMaxTransferFunctionPoints = 64;
inline constexpr std::array<const char*, 6> kFeatureNames{
    {"contours", "silhouettes", "suggestive", "highlights", "ridges", "valleys"}};

struct RenderSettings {
  std::optional<std::string> mode;             // kModes
  std::optional<double> ray_fraction;          // (0, 1]: fixed budget share (no deadline)
  std::optional<std::array<double, 6>> alpha;  // a00,a10,a01,a11,a20,a02, each |a| <= 100
  std::optional<std::map<std::string, double>> features;  // kFeatureNames -> [0, 1]
  std::optional<std::string> view;             // kViews
  std::optional<std::string> shading;          // kShadings
  std::optional<int> ao_samples;               // 0..256
  std::optional<int> spp;                      // 1..64: samples per pixel a still camera converges to
  std::optional<int> jpeg_quality;             // 1..100
  std::optional<Encoding> encoding;            // "jpeg" | "png"
  std::optional<TransferFunctionSpec> transfer_function;  // volume scenes
  std::optional<double> volume_step;           // volume sample spacing in voxels, [0.25, 8]
  bool operator==(const RenderSettings&) const = default;
};

// --- client -> server (WebSocket text messages) ---
struct Hello {
  int protocol = kProtocolVersion;
  std::optional<std::string> token;
  std::string scene;
  int width = 640;
  int height = 480;
  std::optional<double> fps;          // target frame rate; default 30
  std::optional<double> deadline_ms;  // per-frame deadline; default 1000 / fps
  std::optional<CameraSpec> camera;   // default: orbit 30, 20, 2.5
  RenderSettings settings;
  bool operator==(const Hello&) const = default;
};
struct CameraUpdate {
  uint64_t seq = 0;  // increasing; echoed as FrameHeader::camera_seq
  CameraSpec camera;
  bool operator==(const CameraUpdate&) const = default;
};
struct ViewportUpdate {
  int width = 0;
  int height = 0;
  bool operator==(const ViewportUpdate&) const = default;
};
struct SettingsUpdate {
  std::optional<double> fps;
  std::optional<double> deadline_ms;
  RenderSettings settings;
  bool operator==(const SettingsUpdate&) const = default;
};
using ClientMessage = std::variant<Hello, CameraUpdate, ViewportUpdate, SettingsUpdate>;

// --- server -> client (WebSocket text messages) ---
struct Welcome {
  int protocol = kProtocolVersion;
  uint64_t session = 0;
  std::string scene;
  uint64_t triangles = 0;
  std::array<double, 3> bounds_lo{0, 0, 0};
  std::array<double, 3> bounds_hi{0, 0, 0};
  int width = 0;
  int height = 0;
  double fps = 0;
  double deadline_ms = 0;
  bool volume = false;  // a volume scene: transfer_function and volume_step apply
  Limits limits;
  bool operator==(const Welcome&) const = default;
};
struct Stats {
  uint64_t frames = 0;   // frames sent
  uint64_t late = 0;     // frames whose server frame time exceeded the deadline
  uint64_t skipped = 0;  // frame slots lost because the previous frame was still in flight
  double fps = 0;        // frames sent over the last stats interval
  double frame_ms_p50 = 0, frame_ms_p99 = 0, frame_ms_max = 0;  // over the interval
  double traced_share = 0;                                       // of the last frame
  uint64_t bytes = 0;                                            // payload bytes sent in all
  bool operator==(const Stats&) const = default;
};
struct ErrorMessage {
  ErrorCode code = ErrorCode::Internal;
  std::string message;
  bool fatal = true;  // the server closes the session after a fatal error
  bool operator==(const ErrorMessage&) const = default;
};
using ServerMessage = std::variant<Welcome, Stats, ErrorMessage>;

// --- HTTP ---
// POST /api/render body.
struct RenderRequest {
  std::string scene;
  std::optional<CameraSpec> camera;   // default: orbit 30, 20, 2.5
  int width = 1024;
  int height = 768;
  std::optional<double> deadline_ms;  // absent: full quality
  Encoding format = Encoding::Png;
  RenderSettings settings;
  bool operator==(const RenderRequest&) const = default;
};

// Parse and validate. Throw ProtocolError: MalformedJson (not a JSON object), UnknownType,
// InvalidField, InvalidCamera, MessageTooLarge (text over limits.max_message_bytes),
// LimitExceeded (resolution over the limits). Unknown fields are ignored.
ClientMessage parse_client_message(std::string_view text, const Limits& limits = {});
ServerMessage parse_server_message(std::string_view text);
RenderRequest parse_render_request(std::string_view text, const Limits& limits = {});

std::string to_json(const ClientMessage& message);
std::string to_json(const ServerMessage& message);
std::string to_json(const RenderRequest& request);

// The name a message type has on the wire ("hello", "camera", ...).
std::string_view message_type(const ClientMessage& message);
std::string_view message_type(const ServerMessage& message);

// Scene names: 1-64 of [A-Za-z0-9_.-], not starting with '.', or "builtin:" + such a name.
// Anything else (slashes, "..", NUL, spaces) is refused before any lookup.
bool valid_scene_name(std::string_view name);

std::string_view to_string(Encoding encoding);  // "jpeg" | "png"
Encoding parse_encoding(std::string_view name);  // throws ProtocolError(InvalidField)

// Checks a camera the way the engine will (finite, eye != target, up not parallel to the
// view, fov in (0, 180), orbit distance > 0). Throws ProtocolError(InvalidCamera).
void validate_camera(const CameraSpec& camera);

}  // namespace hardline::protocol
