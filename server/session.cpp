#include "session.h"

#include <algorithm>
#include <cmath>

#include "auth.h"
#include "service_error.h"
#include "common/threads.h"
#include "protocol/percentile.h"

namespace hardline {

namespace hp = protocol;
using hp::ErrorCode;

namespace {
double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
void merge(hp::RenderSettings& into, const hp::RenderSettings& s) {
  if (s.mode) into.mode = s.mode;
  if (s.ray_fraction) into.ray_fraction = s.ray_fraction;
  if (s.alpha) into.alpha = s.alpha;
  if (s.features) {
    if (!into.features) into.features.emplace();
    for (const auto& [k, v] : *s.features) (*into.features)[k] = v;
  }
  if (s.view) into.view = s.view;
  if (s.shading) into.shading = s.shading;
  if (s.ao_samples) into.ao_samples = s.ao_samples;
  if (s.spp) into.spp = s.spp;
  if (s.jpeg_quality) into.jpeg_quality = s.jpeg_quality;
  if (s.encoding) into.encoding = s.encoding;
  if (s.transfer_function) into.transfer_function = s.transfer_function;
  if (s.volume_step) into.volume_step = s.volume_step;
}
}  // namespace

Session::Session(ServiceContext& ctx, std::shared_ptr<SessionTransport> transport, uint64_t id, bool authorized,
                 std::string peer)
    : ctx_(ctx), transport_(std::move(transport)), id_(id), authorized_(authorized), peer_(std::move(peer)) {}

Session::~Session() = default;

void Session::start() {
  std::lock_guard lock(mutex_);
  if (ctx_.stopping) {
    state_ = State::Closed;
    transport_->send_text(hp::to_json(hp::ServerMessage{hp::ErrorMessage{ErrorCode::ShuttingDown, "the server is stopping", true}}));
    transport_->close(hp::close_code(ErrorCode::ShuttingDown), "shutting_down");
    return;
  }
  // Nothing is taken before an authenticated hello: no session slot, no thread, no renderer
  // state (a stranger's idle sockets used to take every slot). The connection closes one that
  // sends no valid hello in time (ServerOptions::hello_timeout_s).
}

// At an authenticated hello: a slot of --max-sessions, then the session's render thread.
void Session::take_slot() {
  if (ctx_.admitted.fetch_add(1) >= int64_t(ctx_.max_sessions)) {
    --ctx_.admitted;
    ctx_.metrics.session_refused();
    throw hp::ProtocolError(ErrorCode::TooManySessions,
                            "the server serves " + std::to_string(ctx_.max_sessions) + " sessions, its limit");
  }
  admitted_ = true;
  ctx_.metrics.session_opened();
  render_state_ = ctx_.renderer.new_session_state();
}

void Session::release_slot() {
  if (!admitted_) return;
  admitted_ = false;
  render_state_.reset();
  --ctx_.admitted;
  ctx_.metrics.session_closed();
}

void Session::start_render_thread() {
  {
    std::lock_guard tl(ctx_.threads_mutex);
    ++ctx_.live_threads;
  }
  // The thread owns a reference: the session lives until its loop ends, whatever the socket
  // does. It counts as live until that reference is gone, so the server's teardown, which
  // waits for no live thread, outlives the connection the session may be the last to hold.
  std::thread([self = shared_from_this()]() mutable {
    self->render_loop();
    ServiceContext& ctx = self->ctx_;
    self.reset();
    std::lock_guard tl(ctx.threads_mutex);
    --ctx.live_threads;
    ctx.threads_cv.notify_all();
  }).detach();
}

bool Session::welcomed() {
  std::lock_guard lock(mutex_);
  return state_ != State::AwaitingHello;
}

void Session::fail(ErrorCode code, const std::string& message) {
  if (state_ == State::Closed) return;
  state_ = State::Closed;
  stop_ = true;
  ctx_.metrics.session_error();
  transport_->send_text(hp::to_json(hp::ServerMessage{hp::ErrorMessage{code, message, true}}));
  transport_->close(hp::close_code(code), std::string(hp::error_name(code)));
  cv_.notify_all();
}

void Session::on_text(std::string_view text) {
  std::lock_guard lock(mutex_);
  if (state_ == State::Closed) return;
  try {
    handle(hp::parse_client_message(text, ctx_.limits));
  } catch (...) {
    const ServiceError error = service_error_of(std::current_exception());
    fail(error.code, error.message);
  }
}

void Session::on_binary(size_t bytes) {
  std::lock_guard lock(mutex_);
  fail(ErrorCode::UnexpectedMessage, "clients send text messages only (got " + std::to_string(bytes) + " binary bytes)");
}

void Session::on_transport_error(ErrorCode code, const std::string& message) {
  std::lock_guard lock(mutex_);
  fail(code, message);
}

void Session::on_peer_gone() {
  std::lock_guard lock(mutex_);
  state_ = State::Closed;
  stop_ = true;
  cv_.notify_all();
}

void Session::shutdown() {
  std::lock_guard lock(mutex_);
  shutdown_ = true;
  if (state_ == State::AwaitingHello) {  // no render thread to say goodbye
    state_ = State::Closed;
    transport_->close(hp::close_code(ErrorCode::ShuttingDown), "shutting_down");
  }
  cv_.notify_all();
}

// An address that sent too many wrong tokens is refused whatever it sends now, so a right
// guess is not told apart from a wrong one until its lockout ends.
void Session::check_hello_token(const std::optional<std::string>& token) {
  const int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
  if (const auto wait_s = ctx_.clients.lockout_s(peer_, now))
    throw hp::ProtocolError(ErrorCode::RateLimited, "too many wrong tokens from this address; retry in " +
                                                        std::to_string(*wait_s) + " s");
  if (!token) throw hp::ProtocolError(ErrorCode::Unauthorized, "this server needs a token");
  if (!token_equal(*token, *ctx_.token)) {
    ctx_.clients.token_failed(peer_, now);
    throw hp::ProtocolError(ErrorCode::Unauthorized, "wrong token");
  }
}

// A new size or rate costs what admission control reckons it costs: a session admitted at
// 64x64 does not become 4096x4096 unasked. A refusal keeps the session as it was and tells
// the client why (not fatal).
bool Session::readmitted(int width, int height, double fps, double deadline_ms, const hp::RenderSettings& settings) {
  // What admission reckons with of the settings: the mode and the look's rays.
  const bool same_look = settings.shading == settings_.shading && settings.ao_samples == settings_.ao_samples;
  const bool same_cost = settings.mode == settings_.mode && same_look;
  const bool out_of_full = settings_.mode.value_or("") == "full" && settings.mode.value_or("") != "full" && same_look;
  if (width == width_ && height == height_ && fps == fps_ && deadline_ms == deadline_ms_ && same_cost) return true;
  const bool cheaper = size_t(width) * size_t(height) <= size_t(width_) * size_t(height_) && fps <= fps_ &&
                       deadline_ms >= deadline_ms_ && (same_cost || out_of_full);
  if (auto refused = ctx_.renderer.admit(*render_state_, *scene_, width, height, fps, deadline_ms, settings)) {
    if (cheaper) return true;  // the larger admitted demand stays reserved
    ctx_.metrics.session_refused();
    transport_->send_text(hp::to_json(hp::ServerMessage{hp::ErrorMessage{
        ErrorCode::LimitExceeded, "admission control refused the change, the session goes on as it was: " + *refused,
        false}}));
    return false;
  }
  return true;
}

void Session::handle(const hp::ClientMessage& message) {
  if (const auto* hello = std::get_if<hp::Hello>(&message)) {
    if (state_ != State::AwaitingHello) throw hp::ProtocolError(ErrorCode::UnexpectedMessage, "hello was already sent");
    if (ctx_.token && !authorized_) check_hello_token(hello->token);
    auto scene = ctx_.scenes.get(hello->scene);
    const hp::CameraSpec camera = hello->camera.value_or(hp::OrbitCamera{});
    to_engine_camera(camera, *scene->scene);  // throws CameraError
    fps_ = hello->fps.value_or(hello->deadline_ms ? std::clamp(1000.0 / *hello->deadline_ms, ctx_.limits.min_fps, ctx_.limits.max_fps) : 30.0);
    deadline_ms_ = hello->deadline_ms.value_or(1000.0 / fps_);
    take_slot();
    if (auto refused =
            ctx_.renderer.admit(*render_state_, *scene, hello->width, hello->height, fps_, deadline_ms_, hello->settings)) {
      release_slot();
      ctx_.metrics.session_refused();
      throw hp::ProtocolError(ErrorCode::TooManySessions, "admission control refused this session: " + *refused);
    }
    scene_ = scene;
    camera_ = camera;
    width_ = hello->width;
    height_ = hello->height;
    settings_ = hello->settings;
    state_ = State::Running;
    changed_ = true;
    last_change_ = Clock::now();
    hp::Welcome w;
    w.session = id_;
    w.scene = scene->name;
    w.triangles = scene->scene->triangle_count();
    const Bounds& b = scene->scene->bounds();
    w.bounds_lo = {b.lo.x, b.lo.y, b.lo.z};
    w.bounds_hi = {b.hi.x, b.hi.y, b.hi.z};
    w.width = width_;
    w.height = height_;
    w.fps = fps_;
    w.deadline_ms = deadline_ms_;
    w.volume = scene->scene->data().volume != nullptr;
    w.limits = ctx_.limits;
    transport_->send_text(hp::to_json(hp::ServerMessage{w}));
    start_render_thread();
    cv_.notify_all();
    return;
  }
  if (state_ != State::Running) throw hp::ProtocolError(ErrorCode::UnexpectedMessage, "send hello first");
  if (const auto* c = std::get_if<hp::CameraUpdate>(&message)) {
    to_engine_camera(c->camera, *scene_->scene);  // throws CameraError
    camera_ = c->camera;
    camera_seq_ = c->seq;
    const auto now = Clock::now();
    if (last_camera_at_ != Clock::time_point{}) {
      const double gap = ms_between(last_camera_at_, now);
      camera_interval_ms_ = camera_interval_ms_ > 0.0 ? 0.8 * camera_interval_ms_ + 0.2 * gap : gap;
    }
    last_camera_at_ = now;
  } else if (const auto* v = std::get_if<hp::ViewportUpdate>(&message)) {
    if (!readmitted(v->width, v->height, fps_, deadline_ms_, settings_)) return;
    width_ = v->width;
    height_ = v->height;
  } else if (const auto* s = std::get_if<hp::SettingsUpdate>(&message)) {
    const double fps = s->fps.value_or(fps_);
    const double deadline_ms = s->deadline_ms ? *s->deadline_ms : s->fps ? 1000.0 / fps : deadline_ms_;
    hp::RenderSettings settings = settings_;
    merge(settings, s->settings);
    if (!readmitted(width_, height_, fps, deadline_ms, settings)) return;
    fps_ = fps;
    deadline_ms_ = deadline_ms;
    settings_ = std::move(settings);
  }
  changed_ = true;
  last_change_ = Clock::now();
  cv_.notify_all();
}

void Session::send_stats(Clock::time_point now) {
  const double seconds = ms_between(interval_start_, now) / 1000.0;
  hp::Stats s;
  s.frames = frames_;
  s.late = late_;
  s.skipped = skipped_;
  s.fps = seconds > 0 ? double(interval_ms_.size()) / seconds : 0.0;
  s.frame_ms_p50 = hp::percentile(interval_ms_, 0.5);
  s.frame_ms_p99 = hp::percentile(interval_ms_, 0.99);
  s.frame_ms_max = interval_ms_.empty() ? 0.0 : *std::max_element(interval_ms_.begin(), interval_ms_.end());
  s.bytes = bytes_;
  s.traced_share = last_share_;
  transport_->send_text(hp::to_json(hp::ServerMessage{s}));
  interval_ms_.clear();
  interval_start_ = now;
}

ServiceRequest Session::current_request() const {
  ServiceRequest req;
  req.scene = scene_;
  req.width = width_;
  req.height = height_;
  req.deadline_ms = deadline_ms_;
  req.settings = settings_;
  return req;
}

// One frame per period, paced and phase-locked to the client's camera updates, each rendered
// off the lock and sent with at most one in flight.
void Session::render_loop() {
  name_this_thread("hl-session");
  Clock::time_point next_due = Clock::now();
  interval_start_ = next_due;
  std::unique_lock lock(mutex_);
  while (wait_for_work(lock)) {
    if (!changed_ && !camera_settled(lock)) continue;
    if (!prepared_) {  // calibration and warm-up before the first frame, off its clock
      if (!prepare(lock)) break;
      continue;
    }
    double period_ms = 0.0;  // read once, after the pacing wait: the waits release the lock
    if (!wait_for_start(lock, next_due, period_ms)) break;
    const Clock::time_point t0 = Clock::now();
    schedule_next_start(t0, period_ms, next_due);
    FrameJob job = take_frame_job(t0);
    lock.unlock();
    SentFrame sent = render_and_encode(job);
    lock.lock();
    if (!sent.failure.empty()) {
      fail(ErrorCode::Internal, "rendering failed: " + sent.failure);
      break;
    }
    if (stop_) break;
    send(sent);
  }
  if (shutdown_ && !stop_) {
    // Finish the frame in flight, then say goodbye with "going away".
    cv_.wait_for(lock, std::chrono::seconds(5), [&] { return !in_flight_ || stop_; });
    state_ = State::Closed;
    transport_->close(hp::close_code(ErrorCode::ShuttingDown), "shutting_down");
  }
  release_slot();
}

bool Session::wait_for_work(std::unique_lock<std::mutex>& lock) {
  cv_.wait(lock, [&] {
    return stop_ || shutdown_ || (state_ == State::Running && !in_flight_ && (changed_ || !converged_));
  });
  return !(stop_ || shutdown_);
}

// A moving camera sends an update every period: refining the old view just before the next
// update arrives would hold that update back a whole frame. Refine only once the camera has
// been still for one and a half periods.
bool Session::camera_settled(std::unique_lock<std::mutex>& lock) {
  const auto settled = last_change_ + std::chrono::microseconds(int64_t(1.5e6 / fps_));
  if (Clock::now() >= settled) return true;
  cv_.wait_until(lock, settled, [&] { return stop_ || shutdown_ || changed_; });
  return false;
}

bool Session::prepare(std::unique_lock<std::mutex>& lock) {
  ServiceRequest req = current_request();
  const hp::CameraSpec spec = camera_;
  lock.unlock();
  std::string failure;
  try {
    req.camera = to_engine_camera(spec, *req.scene->scene);
    ctx_.renderer.prepare(req, *render_state_);
  } catch (const std::exception& e) {
    failure = e.what();
  }
  lock.lock();
  if (!failure.empty()) {
    fail(ErrorCode::Internal, "preparing the session failed: " + failure);
    return false;
  }
  prepared_ = true;
  return true;
}

// Pace: at most one frame start per period. Phase-lock to a client that moves its camera at a
// steady cadence: a frame started just before the next update arrives would make that update
// wait a whole frame, every frame. Waiting briefly for it instead skips one stale view once and
// then starts each frame as its update arrives, so latency stays one deadline.
bool Session::wait_for_start(std::unique_lock<std::mutex>& lock, Clock::time_point next_due, double& period_ms) {
  if (Clock::now() < next_due) {
    cv_.wait_until(lock, next_due, [&] { return stop_ || shutdown_; });
    if (stop_ || shutdown_) return false;
  }
  period_ms = 1000.0 / fps_;
  if (changed_ && camera_interval_ms_ > 0.5 * period_ms && camera_interval_ms_ < 1.5 * period_ms) {
    const auto now = Clock::now();
    const auto expected = last_camera_at_ + std::chrono::microseconds(int64_t(camera_interval_ms_ * 1000.0));
    if (ms_between(last_camera_at_, now) > 0.5 * period_ms && expected > now &&
        ms_between(now, expected) < 0.35 * period_ms) {
      const uint64_t seq = camera_seq_;
      cv_.wait_until(lock, expected + std::chrono::milliseconds(2),
                     [&] { return stop_ || shutdown_ || camera_seq_ != seq; });
      if (stop_ || shutdown_) return false;
    }
  }
  return true;
}

void Session::schedule_next_start(Clock::time_point t0, double period_ms, Clock::time_point& next_due) {
  if (frame_id_ > 0 && ms_between(next_due, t0) > period_ms) {
    const auto lost = uint64_t(ms_between(next_due, t0) / period_ms);
    skipped_ += lost;
    for (uint64_t i = 0; i < lost; ++i) ctx_.metrics.frame_skipped();
  }
  next_due = (ms_between(next_due, t0) < period_ms ? next_due : t0) +
             std::chrono::microseconds(int64_t(period_ms * 1000.0));
  // The same phase-lock from the other side: this frame's camera has waited `stale` ms, so
  // the next start may come that much sooner (at most half a period), and within a few
  // frames each one starts as its update arrives. Only for a client whose cadence is the
  // session's rate, so a faster client cannot raise the frame rate.
  if (changed_ && camera_interval_ms_ > 0.9 * period_ms && camera_interval_ms_ < 1.5 * period_ms) {
    const double stale = std::min(ms_between(last_camera_at_, t0), 0.5 * period_ms);
    if (stale > 0.0) next_due -= std::chrono::microseconds(int64_t(stale * 1000.0));
  }
}

// The latest scene (its lines may have been built since), camera and settings.
Session::FrameJob Session::take_frame_job(Clock::time_point t0) {
  try {
    scene_ = ctx_.scenes.get(scene_->name);
  } catch (const std::exception&) {
    // keep the one we hold: resident scenes are never dropped under a session
  }
  FrameJob job;
  job.t0 = t0;
  job.request = current_request();
  job.request.arrival_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(t0.time_since_epoch()).count();
  job.request.mode = changed_ ? FrameMode::Deadline : FrameMode::Refine;
  pass_ = changed_ ? 0 : pass_ + 1;
  job.request.pass = pass_;
  job.camera_seq = camera_seq_;
  job.camera = camera_;
  changed_ = false;
  return job;
}

// Off the lock: the frame, and the binary message that carries it (protocol/PROTOCOL.md).
Session::SentFrame Session::render_and_encode(FrameJob& job) {
  SentFrame out;
  const ServiceRequest& req = job.request;
  try {
    job.request.camera = to_engine_camera(job.camera, *req.scene->scene);
    out.frame = ctx_.renderer.render(req, *render_state_);
  } catch (const std::exception& e) {
    out.failure = e.what();
    return out;
  }
  const ServiceFrame& frame = out.frame;
  hp::FrameHeader& h = out.header;
  h.frame_id = ++frame_id_;
  h.camera_seq = job.camera_seq;
  h.width = uint32_t(frame.width);
  h.height = uint32_t(frame.height);
  h.encoding = frame.encoding;
  h.trace_ms = float(frame.stats.trace_ms);
  h.encode_ms = float(frame.stats.display_encode_ms);
  h.deadline_ms = req.mode == FrameMode::Deadline ? float(req.deadline_ms) : 0.0f;
  h.traced_share = float(frame.stats.traced_share);
  h.pass = req.pass;
  h.flags = uint8_t((req.mode == FrameMode::Refine ? hp::kFlagRefine : 0) |
                    (frame.stats.converged ? hp::kFlagConverged : 0));
  h.frame_ms = float(ms_between(job.t0, Clock::now()));
  if (req.mode == FrameMode::Deadline && h.frame_ms > h.deadline_ms) h.flags |= hp::kFlagLate;
  out.message = hp::encode_frame(h, frame.bytes.data(), frame.bytes.size());
  return out;
}

// With mutex_ held: hands the message to the transport (one in flight) and counts it.
void Session::send(SentFrame& sent) {
  const hp::FrameHeader& h = sent.header;
  const ServiceFrame& frame = sent.frame;
  const bool late = (h.flags & hp::kFlagLate) != 0;
  in_flight_ = true;
  converged_ = frame.stats.converged;
  std::weak_ptr<Session> weak = weak_from_this();
  transport_->send_frame(std::move(sent.message), [weak](bool) {
    if (auto self = weak.lock()) {
      std::lock_guard l(self->mutex_);
      self->in_flight_ = false;
      self->cv_.notify_all();
    }
  });
  ++frames_;
  if (late) ++late_;
  bytes_ += frame.bytes.size();
  last_share_ = frame.stats.traced_share;
  interval_ms_.push_back(h.frame_ms);
  ctx_.metrics.frame(true, h.frame_ms, late, frame.stats.rays, frame.bytes.size());
  const auto now = Clock::now();
  if (ms_between(interval_start_, now) >= 1000.0) send_stats(now);
}

}  // namespace hardline
