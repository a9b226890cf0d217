#pragma once
// A streaming session (PROTOCOL.md "Session"): the message state machine and the paced
// render loop, without any networking. The WebSocket side (http_server.cpp) hands it
// messages and gives it a SessionTransport to send through.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "client_limits.h"
#include "frame_renderer.h"
#include "metrics.h"
#include "protocol/frame.h"
#include "protocol/messages.h"
#include "scene_registry.h"
#include "still_delivery.h"

namespace hardline {

// What every session and request shares.
struct ServiceContext {
  SceneRegistry& scenes;
  FrameRenderer& renderer;
  Metrics& metrics;
  protocol::Limits limits;
  std::optional<std::string> token;  // required everywhere but /healthz when set
  ClientLimits clients;               // connections and wrong tokens per client address
  size_t max_sessions = 16;
  std::atomic<bool> stopping{false};

  // Session render threads alive, so shutdown can wait for the frames in flight.
  std::mutex threads_mutex;
  std::condition_variable threads_cv;
  int live_threads = 0;
  std::atomic<int64_t> admitted{0};
  StillDelivery still_delivery;  // how long stills' answers take to leave (POST /api/render)

  ServiceContext(SceneRegistry& s, FrameRenderer& r, Metrics& m) : scenes(s), renderer(r), metrics(m) {}
};

// The session's way out; implemented over a WebSocket. Callable from any thread; after the
// connection is gone every call does nothing, and a pending send_frame's `done` gets false.
class SessionTransport {
 public:
  virtual ~SessionTransport() = default;
  virtual void send_text(std::string text) = 0;
  virtual void send_frame(std::vector<uint8_t> bytes, std::function<void(bool ok)> done) = 0;
  virtual void close(int code, std::string reason) = 0;  // after the queued messages
};

class Session : public std::enable_shared_from_this<Session> {
 public:
  // `authorized`: the upgrade request carried the right bearer token (else hello must);
  // `peer`: the client's address as ClientLimits counts it.
  Session(ServiceContext& ctx, std::shared_ptr<SessionTransport> transport, uint64_t id, bool authorized,
          std::string peer = {});
  ~Session();

  void start();  // takes nothing yet: the slot and the render thread come with hello
  bool welcomed();  // an authenticated hello was admitted (or the session has ended)
  void on_text(std::string_view text);
  void on_binary(size_t bytes);       // clients send no binary messages: a protocol error
  void on_transport_error(protocol::ErrorCode code, const std::string& message);  // e.g. too big
  void on_peer_gone();                // the socket closed or failed: stop, silently
  void shutdown();                    // the server stops: finish the frame in flight, close 1001

  uint64_t id() const { return id_; }

 private:
  using Clock = std::chrono::steady_clock;
  void fail(protocol::ErrorCode code, const std::string& message);  // error + close, with mutex_ held
  void handle(const protocol::ClientMessage& message);               // with mutex_ held
  void check_hello_token(const std::optional<std::string>& token);   // throws unauthorized, rate_limited
  bool readmitted(int width, int height, double fps, double deadline_ms,
                  const protocol::RenderSettings& settings);  // with mutex_ held
  void render_loop();
  // The loop's steps (render_loop), each with mutex_ held unless it says otherwise.
  struct FrameJob {  // what one frame renders, taken under the lock
    ServiceRequest request;
    protocol::CameraSpec camera;
    uint64_t camera_seq = 0;
    Clock::time_point t0;
  };
  struct SentFrame {  // a rendered frame and its message, or why it failed
    ServiceFrame frame;
    protocol::FrameHeader header;
    std::vector<uint8_t> message;
    std::string failure;
  };
  bool wait_for_work(std::unique_lock<std::mutex>& lock);   // false: stop
  bool camera_settled(std::unique_lock<std::mutex>& lock);  // false: waited instead
  bool prepare(std::unique_lock<std::mutex>& lock);         // false: failed (reported)
  bool wait_for_start(std::unique_lock<std::mutex>& lock, Clock::time_point next_due, double& period_ms);  // false: stop
  void schedule_next_start(Clock::time_point t0, double period_ms, Clock::time_point& next_due);
  FrameJob take_frame_job(Clock::time_point t0);
  SentFrame render_and_encode(FrameJob& job);  // without the lock
  void send(SentFrame& sent);  // moves the message out
  void take_slot();            // at hello; throws too_many_sessions; with mutex_ held
  void release_slot();         // gives the slot back (once)
  void start_render_thread();
  ServiceRequest current_request() const;  // scene, size, deadline, settings; with mutex_ held
  void send_stats(Clock::time_point now);

  ServiceContext& ctx_;
  std::shared_ptr<SessionTransport> transport_;
  const uint64_t id_;
  bool authorized_;
  std::string peer_;
  bool admitted_ = false;

  std::mutex mutex_;
  std::condition_variable cv_;
  enum class State { AwaitingHello, Running, Closed } state_ = State::AwaitingHello;
  bool stop_ = false;       // peer gone or error: the thread exits
  bool shutdown_ = false;   // server stopping: close 1001 after the frame in flight
  bool in_flight_ = false;  // a frame handed to the transport, not yet written
  bool changed_ = true;     // camera, viewport or settings changed since the last frame
  bool converged_ = false;  // the last frame traced every pixel
  Clock::time_point last_change_{};  // when the camera, viewport or settings last changed
  Clock::time_point last_camera_at_{};  // when the latest camera update arrived
  double camera_interval_ms_ = 0.0;    // the client's camera cadence (smoothed); 0: unknown
  std::shared_ptr<const ResidentScene> scene_;
  protocol::CameraSpec camera_ = protocol::OrbitCamera{};
  uint64_t camera_seq_ = 0;
  int width_ = 640, height_ = 480;
  double fps_ = 30.0, deadline_ms_ = 1000.0 / 30.0;
  protocol::RenderSettings settings_;
  std::unique_ptr<SessionState> render_state_;
  std::thread thread_;

  // Render-thread only.
  bool prepared_ = false;
  uint64_t frame_id_ = 0;
  uint32_t pass_ = 0;
  uint64_t frames_ = 0, late_ = 0, skipped_ = 0, bytes_ = 0;
  double last_share_ = 0.0;
  std::vector<double> interval_ms_;
  Clock::time_point interval_start_;
};

}  // namespace hardline
