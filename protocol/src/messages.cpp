#include "protocol/messages.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include <nlohmann/json.hpp>

namespace hardline::protocol {

using nlohmann::json;

namespace {

[[noreturn]] void invalid(const std::string& what) { throw ProtocolError(ErrorCode::InvalidField, what); }
[[noreturn]] void bad_camera(const std::string& what) { throw ProtocolError(ErrorCode::InvalidCamera, what); }

// Never throws on bad UTF-8 from the peer (it is replaced), so an error message can quote input.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

json parse_object(std::string_view text, size_t max_bytes) {
  if (text.size() > max_bytes)
    throw ProtocolError(ErrorCode::MessageTooLarge,
                        "message of " + std::to_string(text.size()) + " bytes, limit " + std::to_string(max_bytes));
  // No message nests deeper than a few levels; a deeper one is refused as it is parsed, so
  // nothing later (an error that quotes it, its dump) recurses 30 000 levels down.
  constexpr int kMaxDepth = 32;
  const json::parser_callback_t depth_limit = [](int depth, json::parse_event_t, json&) {
    if (depth > kMaxDepth)
      throw ProtocolError(ErrorCode::MalformedJson, "message nests deeper than " + std::to_string(kMaxDepth) + " levels");
    return true;
  };
  json j = json::parse(text.begin(), text.end(), depth_limit, false);
  if (j.is_discarded()) throw ProtocolError(ErrorCode::MalformedJson, "message is not valid JSON");
  if (!j.is_object()) throw ProtocolError(ErrorCode::MalformedJson, "message is not a JSON object");
  return j;
}

const json* field(const json& obj, const char* name) {
  auto it = obj.find(name);
  return it == obj.end() ? nullptr : &*it;
}

double get_number(const json& v, const std::string& name, double lo, double hi) {
  if (!v.is_number()) invalid("'" + name + "' must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d) || d < lo || d > hi)
    invalid("'" + name + "' = " + dump(v) + " is outside [" + dump(json(lo)) + ", " + dump(json(hi)) + "]");
  return d;
}
std::optional<double> opt_number(const json& obj, const char* name, double lo, double hi) {
  const json* v = field(obj, name);
  if (!v) return std::nullopt;
  return get_number(*v, name, lo, hi);
}
int64_t get_integer(const json& v, const std::string& name, int64_t lo, int64_t hi) {
  if (!v.is_number()) invalid("'" + name + "' must be an integer");
  if (v.is_number_float()) {
    const double d = v.get<double>();
    if (!std::isfinite(d) || d != std::floor(d)) invalid("'" + name + "' must be an integer");
    if (d < double(lo) || d > double(hi)) invalid("'" + name + "' = " + dump(v) + " is out of range");
    return int64_t(d);
  }
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (hi < 0 || u > uint64_t(hi) || (lo > 0 && u < uint64_t(lo))) invalid("'" + name + "' = " + dump(v) + " is out of range");
    return int64_t(u);
  }
  const int64_t i = v.get<int64_t>();
  if (i < lo || i > hi)
    invalid("'" + name + "' = " + std::to_string(i) + " is outside [" + std::to_string(lo) + ", " +
            std::to_string(hi) + "]");
  return i;
}
std::optional<int> opt_int(const json& obj, const char* name, int lo, int hi) {
  const json* v = field(obj, name);
  if (!v) return std::nullopt;
  return int(get_integer(*v, name, lo, hi));
}
std::string get_string(const json& v, const std::string& name, size_t max_len = 1024) {
  if (!v.is_string()) invalid("'" + name + "' must be a string");
  std::string s = v.get<std::string>();
  if (s.size() > max_len) invalid("'" + name + "' is longer than " + std::to_string(max_len) + " characters");
  return s;
}
template <size_t N>
std::string get_choice(const json& v, const std::string& name, const std::array<const char*, N>& choices) {
  const std::string s = get_string(v, name, 64);
  for (const char* c : choices)
    if (s == c) return s;
  std::string list;
  for (const char* c : choices) list += std::string(list.empty() ? "" : ", ") + c;
  invalid("'" + name + "' = '" + s + "' is not one of " + list);
}

// Resolution: a wrong type is an invalid field; over the cap is a limit.
void parse_size(const json& obj, int& width, int& height, const Limits& limits, bool required) {
  const json* w = field(obj, "width");
  const json* h = field(obj, "height");
  if (required && (!w || !h)) invalid("'width' and 'height' are required");
  if (w) width = int(get_integer(*w, "width", 1, 1 << 30));
  if (h) height = int(get_integer(*h, "height", 1, 1 << 30));
  if (width > limits.max_width || height > limits.max_height)
    throw ProtocolError(ErrorCode::LimitExceeded, std::to_string(width) + "x" + std::to_string(height) +
                                                      " is over the limit of " + std::to_string(limits.max_width) +
                                                      "x" + std::to_string(limits.max_height));
}

// Camera numbers: anything but a finite number (null is what JSON.stringify makes of NaN)
// is an invalid camera, not merely an invalid field.
double cam_number(const json& obj, const char* name, double fallback) {
  const json* v = field(obj, name);
  if (!v) return fallback;
  if (!v->is_number()) bad_camera(std::string("camera '") + name + "' must be a finite number, got " + dump(*v));
  const double d = v->get<double>();
  if (!std::isfinite(d)) bad_camera(std::string("camera '") + name + "' is not finite");
  return d;
}
std::array<double, 3> cam_vec3(const json& obj, const char* name, const std::array<double, 3>& fallback,
                               bool required) {
  const json* v = field(obj, name);
  if (!v) {
    if (required) bad_camera(std::string("camera '") + name + "' is required");
    return fallback;
  }
  if (!v->is_array() || v->size() != 3) bad_camera(std::string("camera '") + name + "' must be [x, y, z]");
  std::array<double, 3> out{};
  for (size_t i = 0; i < 3; ++i) {
    const json& c = (*v)[i];
    if (!c.is_number() || !std::isfinite(c.get<double>()))
      bad_camera(std::string("camera '") + name + "' must hold three finite numbers, got " + dump(*v));
    out[i] = c.get<double>();
  }
  return out;
}

CameraSpec parse_camera(const json& v) {
  if (!v.is_object()) bad_camera("'camera' must be an object");
  const json* kind = field(v, "orbit");
  CameraSpec spec;
  if (field(v, "eye") || field(v, "target")) {
    if (kind) bad_camera("camera: give either 'orbit' or 'eye'/'target', not both");
    LookAtCamera c;
    c.eye = cam_vec3(v, "eye", c.eye, true);
    c.target = cam_vec3(v, "target", c.target, true);
    c.up = cam_vec3(v, "up", c.up, false);
    c.fov = cam_number(v, "fov", c.fov);
    spec = c;
  } else if (kind) {
    if (!kind->is_object()) bad_camera("camera 'orbit' must be an object");
    OrbitCamera c;
    c.azimuth = cam_number(*kind, "azimuth", c.azimuth);
    c.elevation = cam_number(*kind, "elevation", c.elevation);
    c.distance = cam_number(*kind, "distance", c.distance);
    c.fov = cam_number(v, "fov", c.fov);
    spec = c;
  } else {
    bad_camera("camera needs 'orbit' {azimuth, elevation, distance} or 'eye' and 'target'");
  }
  validate_camera(spec);
  return spec;
}

json camera_json(const CameraSpec& spec) {
  if (const auto* o = std::get_if<OrbitCamera>(&spec))
    return {{"orbit", {{"azimuth", o->azimuth}, {"elevation", o->elevation}, {"distance", o->distance}}},
            {"fov", o->fov}};
  const auto& l = std::get<LookAtCamera>(spec);
  return {{"eye", l.eye}, {"target", l.target}, {"up", l.up}, {"fov", l.fov}};
}

TransferFunctionSpec parse_transfer_function_spec(const json& v) {
  TransferFunctionSpec tf;
  if (v.is_string()) {
    tf.preset = get_choice(v, "transfer_function", kTransferFunctionPresets);
    return tf;
  }
  if (!v.is_object()) invalid("'transfer_function' must be a preset name or {\"points\": [[value, r, g, b, opacity], ...]}");
  if (const json* n = field(v, "name")) tf.name = get_string(*n, "transfer_function.name", 64);
  const json* pts = field(v, "points");
  if (!pts || !pts->is_array() || pts->empty() || pts->size() > kMaxTransferFunctionPoints)
    invalid("'transfer_function.points' must be an array of 1 to " + std::to_string(kMaxTransferFunctionPoints) +
            " points [value, r, g, b, opacity]");
  for (size_t i = 0; i < pts->size(); ++i) {
    const json& p = (*pts)[i];
    const std::string where = "transfer_function.points[" + std::to_string(i) + "]";
    if (!p.is_array() || p.size() != 5) invalid("'" + where + "' must be [value, r, g, b, opacity]");
    std::array<double, 5> a{};
    for (size_t k = 0; k < 5; ++k) a[k] = get_number(p[k], where + "[" + std::to_string(k) + "]", 0.0, 1.0);
    // Compared as the engine holds them (single precision, TransferFunction's TfPoint): two
    // values apart as doubles but equal as floats (0 and 1e-50) would pass here and fail the
    // session's frame with an internal error instead of this message.
    if (!tf.points.empty() && !(float(a[0]) > float(tf.points.back()[0])))
      invalid("'" + where + "': values must be strictly increasing (at single precision)");
    tf.points.push_back(a);
  }
  return tf;
}

json transfer_function_json(const TransferFunctionSpec& tf) {
  if (tf.preset) return *tf.preset;
  return {{"name", tf.name}, {"points", tf.points}};
}

RenderSettings parse_settings(const json& obj) {
  RenderSettings s;
  if (const json* v = field(obj, "mode")) s.mode = get_choice(*v, "mode", kModes);
  if (const json* v = field(obj, "ray_fraction")) {
    s.ray_fraction = get_number(*v, "ray_fraction", 0.0, 1.0);
    if (*s.ray_fraction <= 0.0) invalid("'ray_fraction' must be above 0");
  }
  if (const json* v = field(obj, "alpha")) {
    if (!v->is_array() || v->size() != 6) invalid("'alpha' must be [a00, a10, a01, a11, a20, a02]");
    std::array<double, 6> a{};
    for (size_t i = 0; i < 6; ++i) a[i] = get_number((*v)[i], "alpha[" + std::to_string(i) + "]", -100.0, 100.0);
    s.alpha = a;
  }
  if (const json* v = field(obj, "features")) {
    if (!v->is_object()) invalid("'features' must be an object {name: priority}");
    std::map<std::string, double> f;
    for (auto it = v->begin(); it != v->end(); ++it) {
      if (std::find_if(kFeatureNames.begin(), kFeatureNames.end(), [&](const char* n) { return it.key() == n; }) ==
          kFeatureNames.end())
        invalid("'features' has an unknown feature type '" + it.key() +
                "' (contours, silhouettes, suggestive, highlights, ridges, valleys)");
      f[it.key()] = get_number(it.value(), "features." + it.key(), 0.0, 1.0);
    }
    s.features = f;
  }
  if (const json* v = field(obj, "view")) s.view = get_choice(*v, "view", kViews);
  if (const json* v = field(obj, "shading")) s.shading = get_choice(*v, "shading", kShadings);
  s.ao_samples = opt_int(obj, "ao_samples", 0, 256);
  s.spp = opt_int(obj, "spp", 1, 64);
  s.jpeg_quality = opt_int(obj, "jpeg_quality", 1, 100);
  if (const json* v = field(obj, "encoding")) s.encoding = parse_encoding(get_string(*v, "encoding", 16));
  if (const json* v = field(obj, "transfer_function")) s.transfer_function = parse_transfer_function_spec(*v);
  if (const json* v = field(obj, "volume_step")) s.volume_step = get_number(*v, "volume_step", 0.25, 8.0);
  return s;
}

void settings_json(const RenderSettings& s, json& j) {
  if (s.mode) j["mode"] = *s.mode;
  if (s.ray_fraction) j["ray_fraction"] = *s.ray_fraction;
  if (s.alpha) j["alpha"] = *s.alpha;
  if (s.features) j["features"] = *s.features;
  if (s.view) j["view"] = *s.view;
  if (s.shading) j["shading"] = *s.shading;
  if (s.ao_samples) j["ao_samples"] = *s.ao_samples;
  if (s.spp) j["spp"] = *s.spp;
  if (s.jpeg_quality) j["jpeg_quality"] = *s.jpeg_quality;
  if (s.encoding) j["encoding"] = to_string(*s.encoding);
  if (s.transfer_function) j["transfer_function"] = transfer_function_json(*s.transfer_function);
  if (s.volume_step) j["volume_step"] = *s.volume_step;
}

std::string required_type(const json& j) {
  const json* t = field(j, "type");
  if (!t) throw ProtocolError(ErrorCode::UnknownType, "message has no 'type'");
  if (!t->is_string()) throw ProtocolError(ErrorCode::UnknownType, "'type' must be a string");
  return t->get<std::string>();
}

std::string scene_field(const json& j) {
  const json* v = field(j, "scene");
  if (!v) invalid("'scene' is required");
  std::string name = get_string(*v, "scene", 256);
  if (!valid_scene_name(name))
    throw ProtocolError(ErrorCode::InvalidSceneName,
                        "scene name " + dump(json(name)) + " is not a name: 1-64 of A-Z a-z 0-9 _ . -, or builtin:NAME");
  return name;
}

// An integer field of a server message: a JSON integer, or a float with an integral value,
// inside T's range. A bare get<T>() casts an out-of-range float with undefined behaviour
// (66666666666666634567 parses as a double) and wraps a negative into an unsigned type.
template <typename T>
T server_integer(const json& obj, const char* name) {
  const json& v = obj.at(name);  // json::out_of_range when absent, as for every other field
  constexpr T lo = std::numeric_limits<T>::min(), hi = std::numeric_limits<T>::max();
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (u <= uint64_t(hi)) return T(u);
  } else if (v.is_number_integer()) {
    const int64_t i = v.get<int64_t>();
    if (i >= 0 ? uint64_t(i) <= uint64_t(hi) : (std::is_signed_v<T> && i >= int64_t(lo))) return T(i);
  } else if (v.is_number_float()) {
    // Every integral double in [-2^digits, 2^digits) converts exactly to T (digits: T's value bits).
    const double d = v.get<double>(), limit = std::ldexp(1.0, std::numeric_limits<T>::digits);
    if (std::isfinite(d) && d == std::floor(d) && d >= (std::is_signed_v<T> ? -limit : 0.0) && d < limit) return T(d);
  } else {
    invalid(std::string("'") + name + "' must be an integer");
  }
  invalid(std::string("'") + name + "' = " + dump(v) + " is not an integer in [" + std::to_string(lo) + ", " +
          std::to_string(hi) + "]");
}

json limits_json(const Limits& l) {
  return {{"max_width", l.max_width},         {"max_height", l.max_height},
          {"max_message_bytes", l.max_message_bytes}, {"min_fps", l.min_fps},
          {"max_fps", l.max_fps},             {"min_deadline_ms", l.min_deadline_ms},
          {"max_deadline_ms", l.max_deadline_ms}};
}

}  // namespace

bool valid_scene_name(std::string_view name) {
  if (name.rfind("builtin:", 0) == 0) name.remove_prefix(8);
  if (name.empty() || name.size() > 64 || name[0] == '.') return false;
  for (char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
          c == '.'))
      return false;
  return name.find("..") == std::string_view::npos;
}

std::string_view to_string(Encoding e) { return e == Encoding::Png ? "png" : "jpeg"; }
Encoding parse_encoding(std::string_view name) {
  if (name == "jpeg" || name == "jpg") return Encoding::Jpeg;
  if (name == "png") return Encoding::Png;
  invalid("encoding '" + std::string(name) + "' is not jpeg or png");
}

void validate_camera(const CameraSpec& spec) {
  auto finite = [](double d) { return std::isfinite(d); };
  if (const auto* o = std::get_if<OrbitCamera>(&spec)) {
    if (!finite(o->azimuth) || !finite(o->elevation) || !finite(o->distance) || !finite(o->fov))
      bad_camera("camera has a non-finite value");
    if (o->distance <= 0.0 || o->distance > 1e6) bad_camera("orbit distance must be in (0, 1e6]");
    if (std::abs(o->elevation) >= 90.0) bad_camera("orbit elevation must be inside (-90, 90)");
  } else {
    const auto& l = std::get<LookAtCamera>(spec);
    for (int i = 0; i < 3; ++i)
      if (!finite(l.eye[i]) || !finite(l.target[i]) || !finite(l.up[i]) || std::abs(l.eye[i]) > 1e18 ||
          std::abs(l.target[i]) > 1e18 || std::abs(l.up[i]) > 1e18)
        bad_camera("camera has a non-finite value");
    const double d[3] = {l.target[0] - l.eye[0], l.target[1] - l.eye[1], l.target[2] - l.eye[2]};
    const double dl = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double ul = std::sqrt(l.up[0] * l.up[0] + l.up[1] * l.up[1] + l.up[2] * l.up[2]);
    if (!(dl > 0.0)) bad_camera("camera eye equals target");
    if (!(ul > 0.0)) bad_camera("camera up is zero");
    const double c[3] = {d[1] * l.up[2] - d[2] * l.up[1], d[2] * l.up[0] - d[0] * l.up[2],
                         d[0] * l.up[1] - d[1] * l.up[0]};
    if (std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]) <= 1e-6 * dl * ul)
      bad_camera("camera up is parallel to the view direction");
  }
  const double fov = std::visit([](const auto& c) { return c.fov; }, spec);
  if (!finite(fov) || fov <= 0.0 || fov >= 180.0) bad_camera("camera fov must be inside (0, 180) degrees");
}

ClientMessage parse_client_message(std::string_view text, const Limits& limits) {
  const json j = parse_object(text, limits.max_message_bytes);
  const std::string type = required_type(j);
  if (type == "hello") {
    Hello h;
    if (const json* v = field(j, "protocol")) h.protocol = int(get_integer(*v, "protocol", 0, 1 << 20));
    if (h.protocol != kProtocolVersion)
      throw ProtocolError(ErrorCode::UnsupportedVersion, "protocol " + std::to_string(h.protocol) +
                                                             " is not supported (this server speaks " +
                                                             std::to_string(kProtocolVersion) + ")");
    if (const json* v = field(j, "token")) h.token = get_string(*v, "token", 4096);
    h.scene = scene_field(j);
    parse_size(j, h.width, h.height, limits, false);
    h.fps = opt_number(j, "fps", limits.min_fps, limits.max_fps);
    h.deadline_ms = opt_number(j, "deadline_ms", limits.min_deadline_ms, limits.max_deadline_ms);
    if (const json* v = field(j, "camera")) h.camera = parse_camera(*v);
    if (const json* v = field(j, "settings")) {
      if (!v->is_object()) invalid("'settings' must be an object");
      h.settings = parse_settings(*v);
    }
    return h;
  }
  if (type == "camera") {
    CameraUpdate c;
    const json* seq = field(j, "seq");
    if (!seq) invalid("'seq' is required");
    c.seq = uint64_t(get_integer(*seq, "seq", 0, int64_t(1) << 53));
    const json* cam = field(j, "camera");
    if (!cam) bad_camera("'camera' is required");
    c.camera = parse_camera(*cam);
    return c;
  }
  if (type == "viewport") {
    ViewportUpdate v;
    parse_size(j, v.width, v.height, limits, true);
    return v;
  }
  if (type == "settings") {
    SettingsUpdate s;
    s.fps = opt_number(j, "fps", limits.min_fps, limits.max_fps);
    s.deadline_ms = opt_number(j, "deadline_ms", limits.min_deadline_ms, limits.max_deadline_ms);
    s.settings = parse_settings(j);
    return s;
  }
  throw ProtocolError(ErrorCode::UnknownType,
                      "unknown message type '" + dump(json(type)) + "' (hello, camera, viewport, settings)");
}

std::string_view message_type(const ClientMessage& m) {
  static constexpr const char* names[] = {"hello", "camera", "viewport", "settings"};
  return names[m.index()];
}
std::string_view message_type(const ServerMessage& m) {
  static constexpr const char* names[] = {"welcome", "stats", "error"};
  return names[m.index()];
}

std::string to_json(const ClientMessage& message) {
  json j;
  j["type"] = std::string(message_type(message));
  if (const auto* h = std::get_if<Hello>(&message)) {
    j["protocol"] = h->protocol;
    if (h->token) j["token"] = *h->token;
    j["scene"] = h->scene;
    j["width"] = h->width;
    j["height"] = h->height;
    if (h->fps) j["fps"] = *h->fps;
    if (h->deadline_ms) j["deadline_ms"] = *h->deadline_ms;
    if (h->camera) j["camera"] = camera_json(*h->camera);
    json s = json::object();
    settings_json(h->settings, s);
    if (!s.empty()) j["settings"] = s;
  } else if (const auto* c = std::get_if<CameraUpdate>(&message)) {
    j["seq"] = c->seq;
    j["camera"] = camera_json(c->camera);
  } else if (const auto* v = std::get_if<ViewportUpdate>(&message)) {
    j["width"] = v->width;
    j["height"] = v->height;
  } else if (const auto* s = std::get_if<SettingsUpdate>(&message)) {
    if (s->fps) j["fps"] = *s->fps;
    if (s->deadline_ms) j["deadline_ms"] = *s->deadline_ms;
    settings_json(s->settings, j);
  }
  return dump(j);
}

std::string to_json(const ServerMessage& message) {
  json j;
  j["type"] = std::string(message_type(message));
  if (const auto* w = std::get_if<Welcome>(&message)) {
    j["protocol"] = w->protocol;
    j["session"] = w->session;
    j["scene"] = w->scene;
    j["triangles"] = w->triangles;
    j["bounds"] = {{"lo", w->bounds_lo}, {"hi", w->bounds_hi}};
    j["width"] = w->width;
    j["height"] = w->height;
    j["fps"] = w->fps;
    j["deadline_ms"] = w->deadline_ms;
    if (w->volume) j["volume"] = true;
    j["limits"] = limits_json(w->limits);
  } else if (const auto* s = std::get_if<Stats>(&message)) {
    j["frames"] = s->frames;
    j["late"] = s->late;
    j["skipped"] = s->skipped;
    j["fps"] = s->fps;
    j["frame_ms"] = {{"p50", s->frame_ms_p50}, {"p99", s->frame_ms_p99}, {"max", s->frame_ms_max}};
    j["traced_share"] = s->traced_share;
    j["bytes"] = s->bytes;
  } else if (const auto* e = std::get_if<ErrorMessage>(&message)) {
    j["code"] = std::string(error_name(e->code));
    j["close_code"] = close_code(e->code);
    j["message"] = e->message;
    j["fatal"] = e->fatal;
  }
  return dump(j);
}

ServerMessage parse_server_message(std::string_view text) {
  const json j = parse_object(text, size_t(16) << 20);
  const std::string type = required_type(j);
  try {
    if (type == "welcome") {
      Welcome w;
      w.protocol = server_integer<int>(j, "protocol");
      w.session = server_integer<uint64_t>(j, "session");
      w.scene = j.at("scene").get<std::string>();
      w.triangles = server_integer<uint64_t>(j, "triangles");
      w.bounds_lo = j.at("bounds").at("lo").get<std::array<double, 3>>();
      w.bounds_hi = j.at("bounds").at("hi").get<std::array<double, 3>>();
      w.width = server_integer<int>(j, "width");
      w.height = server_integer<int>(j, "height");
      w.fps = j.at("fps").get<double>();
      w.deadline_ms = j.at("deadline_ms").get<double>();
      if (const json* v = field(j, "volume")) w.volume = v->get<bool>();
      const json& l = j.at("limits");
      w.limits.max_width = server_integer<int>(l, "max_width");
      w.limits.max_height = server_integer<int>(l, "max_height");
      w.limits.max_message_bytes = server_integer<size_t>(l, "max_message_bytes");
      w.limits.min_fps = l.at("min_fps").get<double>();
      w.limits.max_fps = l.at("max_fps").get<double>();
      w.limits.min_deadline_ms = l.at("min_deadline_ms").get<double>();
      w.limits.max_deadline_ms = l.at("max_deadline_ms").get<double>();
      return w;
    }
    if (type == "stats") {
      Stats s;
      s.frames = server_integer<uint64_t>(j, "frames");
      s.late = server_integer<uint64_t>(j, "late");
      s.skipped = server_integer<uint64_t>(j, "skipped");
      s.fps = j.at("fps").get<double>();
      s.frame_ms_p50 = j.at("frame_ms").at("p50").get<double>();
      s.frame_ms_p99 = j.at("frame_ms").at("p99").get<double>();
      s.frame_ms_max = j.at("frame_ms").at("max").get<double>();
      s.traced_share = j.at("traced_share").get<double>();
      s.bytes = server_integer<uint64_t>(j, "bytes");
      return s;
    }
    if (type == "error") {
      ErrorMessage e;
      e.code = parse_error_code(j.at("code").get<std::string>());
      e.message = j.at("message").get<std::string>();
      e.fatal = j.at("fatal").get<bool>();
      return e;
    }
  } catch (const json::exception& e) {
    invalid(std::string("server message '") + type + "': " + e.what());
  }
  throw ProtocolError(ErrorCode::UnknownType, "unknown server message type '" + dump(json(type)) + "'");
}

RenderRequest parse_render_request(std::string_view text, const Limits& limits) {
  const json j = parse_object(text, limits.max_message_bytes);
  RenderRequest r;
  r.scene = scene_field(j);
  if (const json* v = field(j, "camera")) r.camera = parse_camera(*v);
  parse_size(j, r.width, r.height, limits, false);
  r.deadline_ms = opt_number(j, "deadline_ms", limits.min_deadline_ms, limits.max_deadline_ms);
  if (const json* v = field(j, "format")) r.format = parse_encoding(get_string(*v, "format", 16));
  if (const json* v = field(j, "settings")) {
    if (!v->is_object()) invalid("'settings' must be an object");
    r.settings = parse_settings(*v);
  }
  return r;
}

std::string to_json(const RenderRequest& r) {
  json j;
  j["scene"] = r.scene;
  if (r.camera) j["camera"] = camera_json(*r.camera);
  j["width"] = r.width;
  j["height"] = r.height;
  if (r.deadline_ms) j["deadline_ms"] = *r.deadline_ms;
  j["format"] = std::string(to_string(r.format));
  json s = json::object();
  settings_json(r.settings, s);
  if (!s.empty()) j["settings"] = s;
  return dump(j);
}

}  // namespace hardline::protocol
