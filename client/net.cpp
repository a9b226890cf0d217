// All of Boost.Beast in the clients lives here (TOOLCHAIN.md "Build cost").
#include "net.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <functional>
#include <stdexcept>
#include <thread>
#include <utility>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

namespace hardline::client {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
namespace hp = protocol;
using Clock = std::chrono::steady_clock;

Url parse_url(const std::string& url) {
  std::string rest = url;
  for (const char* scheme : {"http://", "ws://"})
    if (rest.rfind(scheme, 0) == 0) rest = rest.substr(std::string(scheme).size());
  if (rest.find("://") != std::string::npos) throw std::invalid_argument("--url: only http:// and ws:// (got " + url + ")");
  rest = rest.substr(0, rest.find('/'));
  Url u;
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size())
    throw std::invalid_argument("--url wants http://HOST:PORT (got " + url + ")");
  u.host = rest.substr(0, colon);
  u.port = rest.substr(colon + 1);
  if (u.host.size() > 2 && u.host.front() == '[') u.host = u.host.substr(1, u.host.size() - 2);
  return u;
}

// The endpoint to connect to (the first of `results`), with `socket` opened and bound to
// url.local_address when one is given (the abuse harness comes from many loopback addresses,
// as many clients would).
tcp::endpoint bound_for(tcp::socket& socket, const Url& url, const tcp::resolver::results_type& results,
                        beast::error_code& ec) {
  if (results.empty()) {
    ec = net::error::host_not_found;
    return {};
  }
  const tcp::endpoint to = *results.begin();
  if (!url.local_address.empty()) {
    const auto from = net::ip::make_address(url.local_address, ec);
    if (!ec) socket.open(to.protocol(), ec);
    if (!ec) socket.bind(tcp::endpoint(from, 0), ec);
  }
  return to;
}

HttpResult http_request(const Url& url, const std::string& method, const std::string& target, const std::string& body,
                        const std::optional<std::string>& token, const std::string& content_type,
                        std::chrono::milliseconds timeout) {
  net::io_context ioc;
  tcp::resolver resolver(ioc);
  beast::tcp_stream stream(ioc);
  beast::error_code ec;
  auto results = resolver.resolve(url.host, url.port, ec);
  if (ec) throw std::runtime_error("cannot resolve " + url.host + ": " + ec.message());
  const tcp::endpoint to = bound_for(stream.socket(), url, results, ec);
  if (ec) throw std::runtime_error("cannot connect from " + url.local_address + ": " + ec.message());
  stream.expires_after(timeout);
  HttpResult out;
  std::string failure;
  stream.async_connect(to, [&](beast::error_code e) {
    if (e) {
      failure = "cannot connect to " + url.host + ":" + url.port + ": " + e.message();
      return;
    }
    auto req = std::make_shared<http::request<http::string_body>>(http::string_to_verb(method), target, 11);
    req->set(http::field::host, url.host);
    req->set(http::field::user_agent, "hardline-client");
    if (token) req->set(http::field::authorization, "Bearer " + *token);
    if (!body.empty() || method == "POST") {
      req->set(http::field::content_type, content_type);
      req->body() = body;
    }
    req->keep_alive(false);
    req->prepare_payload();
    http::async_write(stream, *req, [&, req](beast::error_code e2, size_t) {
      if (e2) {
        failure = "request failed: " + e2.message();
        return;
      }
      auto buffer = std::make_shared<beast::flat_buffer>();
      auto parser = std::make_shared<http::response_parser<http::string_body>>();
      parser->body_limit(size_t(1) << 30);
      http::async_read(stream, *buffer, *parser, [&, buffer, parser](beast::error_code e3, size_t) {
        if (e3) {
          failure = "response failed: " + e3.message();
          return;
        }
        auto& res = parser->get();
        out.status = res.result_int();
        for (const auto& f : res) {
          std::string name(f.name_string());
          std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return char(std::tolower(c)); });
          out.headers[name] = std::string(f.value());
        }
        out.body = std::move(res.body());
      });
    });
  });
  ioc.run();
  if (!failure.empty()) throw std::runtime_error(failure);
  return out;
}

// --- WsClient ---
struct WsClient::Impl {
  net::io_context ioc;
  websocket::stream<beast::tcp_stream> ws{ioc};
  beast::flat_buffer buffer;
  bool open = false;
  bool pending = false;  // an async_read started and not yet completed
  bool done = false;
  beast::error_code result;
};

WsClient::WsClient() : impl_(std::make_unique<Impl>()) {}
WsClient::~WsClient() { abort(); }

bool WsClient::connect(const Url& url, const std::string& target, const std::optional<std::string>& bearer, int* status,
                       std::string* error) {
  Impl& m = *impl_;
  if (status) *status = 0;
  beast::error_code ec;
  tcp::resolver resolver(m.ioc);
  auto results = resolver.resolve(url.host, url.port, ec);
  tcp::endpoint to;
  if (!ec) to = bound_for(beast::get_lowest_layer(m.ws).socket(), url, results, ec);
  if (!ec) beast::get_lowest_layer(m.ws).connect(to, ec);
  if (ec) {
    if (error) *error = ec.message();
    return false;
  }
  beast::error_code ignored;  // camera updates are small: send them at once (no Nagle delay)
  beast::get_lowest_layer(m.ws).socket().set_option(tcp::no_delay(true), ignored);
  m.ws.set_option(websocket::stream_base::decorator([bearer](websocket::request_type& req) {
    req.set(http::field::user_agent, "hardline-client");
    if (bearer) req.set(http::field::authorization, "Bearer " + *bearer);
  }));
  // The asynchronous handshake keeps a declined upgrade's response (the synchronous one drops it).
  websocket::response_type res;
  bool done = false;
  m.ws.async_handshake(res, url.host + ":" + url.port, target, [&](beast::error_code e) {
    done = true;
    ec = e;
  });
  m.ioc.restart();
  m.ioc.run_for(std::chrono::seconds(30));
  if (!done) ec = net::error::timed_out;
  if (ec) {
    if (status) *status = res.result_int();
    if (error) *error = ec.message() + (res.body().empty() ? "" : ": " + res.body());
    return false;
  }
  m.ws.read_message_max(size_t(256) << 20);
  m.open = true;
  return true;
}

namespace {
// Runs the io_context until `done` or the timeout; a pending read keeps its place.
bool run_until(net::io_context& ioc, const bool& done, std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  while (!done && Clock::now() < until) {
    ioc.restart();
    ioc.run_one_for(until - Clock::now());
  }
  return done;
}
}  // namespace

static bool ws_write(net::io_context& ioc, websocket::stream<beast::tcp_stream>& ws,
                     const std::string& data, bool binary) {
  bool done = false;
  beast::error_code result;
  ws.binary(binary);
  ws.async_write(net::buffer(data), [&](beast::error_code ec, size_t) {
    done = true;
    result = ec;
  });
  if (!run_until(ioc, done, std::chrono::seconds(10))) return false;
  return !result;
}

bool WsClient::send_text(const std::string& text) {
  if (!impl_->open) return false;
  return ws_write(impl_->ioc, impl_->ws, text, false);
}

bool WsClient::send_binary(const std::string& bytes) {
  if (!impl_->open) return false;
  return ws_write(impl_->ioc, impl_->ws, bytes, true);
}

WsClient::Message WsClient::read(std::chrono::milliseconds timeout) {
  Impl& m = *impl_;
  Message out;
  if (!m.open && !m.pending) {
    out.kind = Message::Kind::Error;
    out.data = "not connected";
    return out;
  }
  if (!m.pending) {
    m.pending = true;
    m.done = false;
    m.buffer.clear();
    m.ws.async_read(m.buffer, [&m](beast::error_code ec, size_t) {
      m.done = true;
      m.result = ec;
    });
  }
  if (!run_until(m.ioc, m.done, timeout)) {
    out.kind = Message::Kind::Timeout;  // the read stays pending; the next read() continues it
    return out;
  }
  m.pending = false;
  const beast::error_code result = m.result;
  if (result == websocket::error::closed) {
    out.kind = Message::Kind::Closed;
    out.close_code = int(m.ws.reason().code);
    out.close_reason = std::string(m.ws.reason().reason.data(), m.ws.reason().reason.size());
    m.open = false;
    return out;
  }
  if (result) {
    out.kind = Message::Kind::Error;
    out.data = result.message();
    m.open = false;
    return out;
  }
  out.kind = m.ws.got_text() ? Message::Kind::Text : Message::Kind::Binary;
  out.data = beast::buffers_to_string(m.buffer.data());
  return out;
}

void WsClient::close(int code) {
  Impl& m = *impl_;
  if (!m.open) return;
  bool done = false;
  m.ws.async_close(websocket::close_reason(static_cast<websocket::close_code>(code)),
                   [&done](beast::error_code) { done = true; });
  run_until(m.ioc, done, std::chrono::seconds(5));
  if (m.pending) run_until(m.ioc, m.done, std::chrono::seconds(1));
  m.pending = false;
  m.open = false;
}

void WsClient::abort() {
  if (!impl_) return;
  beast::error_code ec;
  beast::get_lowest_layer(impl_->ws).socket().close(ec);
  impl_->open = false;
}

// --- the load harness ---
namespace {

double seconds_since(Clock::time_point t0, Clock::time_point t) { return std::chrono::duration<double>(t - t0).count(); }

class LoadSession : public std::enable_shared_from_this<LoadSession> {
 public:
  LoadSession(net::io_context& ioc, const LoadOptions& options, int index, const tcp::resolver::results_type& endpoints,
              Clock::time_point end)
      : ws_(net::make_strand(ioc)), timer_(ws_.get_executor()), options_(options), endpoints_(endpoints), end_(end) {
    record_.index = index;
  }
  SessionRecord& record() { return record_; }

  void start() {
    beast::get_lowest_layer(ws_).expires_after(std::chrono::seconds(10));
    beast::get_lowest_layer(ws_).async_connect(endpoints_, [self = shared_from_this()](beast::error_code ec,
                                                                                       const tcp::endpoint&) {
      if (ec) return self->error("connect: " + ec.message());
      beast::get_lowest_layer(self->ws_).expires_never();
      beast::error_code ignored;  // small camera updates go out at once (no Nagle delay)
      beast::get_lowest_layer(self->ws_).socket().set_option(tcp::no_delay(true), ignored);
      self->ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::client));
      const auto token = self->options_.token;
      self->ws_.set_option(websocket::stream_base::decorator([token](websocket::request_type& req) {
        req.set(http::field::user_agent, "hardline-client load");
        if (token) req.set(http::field::authorization, "Bearer " + *token);
      }));
      self->ws_.read_message_max(size_t(256) << 20);
      self->ws_.async_handshake(self->options_.url.host + ":" + self->options_.url.port, "/api/stream",
                                [self](beast::error_code ec2) {
                                  if (ec2) return self->error("handshake: " + ec2.message());
                                  self->send_hello();
                                  self->do_read();
                                });
    });
  }

  void stop() {
    net::post(ws_.get_executor(), [self = shared_from_this()] {
      self->stopping_ = true;
      self->timer_.cancel();
      if (self->open_ && !self->closing_) {
        self->closing_ = true;
        self->queue_.push_back({true, ""});
        self->pump();
      }
    });
  }

 private:
  hp::OrbitCamera camera_at(double t) const {
    hp::OrbitCamera c;
    c.azimuth = std::fmod(360.0 * record_.index / std::max(1, options_.sessions) + 360.0 * t / options_.orbit_period_s, 360.0);
    c.elevation = 20.0;
    c.distance = 2.5;
    return c;
  }

  void send_hello() {
    open_ = true;
    hp::Hello h;
    h.scene = options_.scene;
    h.width = options_.width;
    h.height = options_.height;
    h.fps = options_.fps;
    h.deadline_ms = options_.deadline_ms;
    h.camera = camera_at(0.0);
    h.settings = options_.settings;
    if (options_.token) h.token = options_.token;
    send(hp::to_json(hp::ClientMessage{h}));
  }

  void send(std::string text) {
    queue_.push_back({false, std::move(text)});
    pump();
  }
  void pump() {
    if (writing_ || queue_.empty() || !open_) return;
    writing_ = true;
    if (queue_.front().close) {
      ws_.async_close(websocket::close_code::normal, [self = shared_from_this()](beast::error_code) {
        self->writing_ = false;
        self->queue_.clear();
      });
      return;
    }
    ws_.text(true);
    ws_.async_write(net::buffer(queue_.front().text), [self = shared_from_this()](beast::error_code ec, size_t) {
      self->writing_ = false;
      self->queue_.pop_front();
      if (ec) return;  // the read side reports the failure
      self->pump();
    });
  }

  void tick() {
    if (stopping_) return;
    const auto now = Clock::now();
    if (now >= end_) return;
    // One camera update per frame period; if the last one is still being written, skip.
    if (queue_.empty()) {
      hp::CameraUpdate c;
      c.seq = ++seq_;
      c.camera = camera_at(seconds_since(welcome_, now));
      sent_[c.seq] = now;
      while (sent_.size() > 512) sent_.erase(sent_.begin());
      ++record_.camera_updates;
      send(hp::to_json(hp::ClientMessage{c}));
    }
    next_tick_ += std::chrono::microseconds(int64_t(1e6 / options_.fps));
    if (next_tick_ < now) next_tick_ = now;
    timer_.expires_at(next_tick_);
    timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (!ec) self->tick();
    });
  }

  void do_read() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, size_t) {
      if (ec) {
        self->open_ = false;
        self->timer_.cancel();
        if (ec == websocket::error::closed) {
          const int code = int(self->ws_.reason().code);
          if (!self->stopping_ && code != 1000)
            self->error_once("closed " + std::to_string(code) + " " + std::string(self->ws_.reason().reason.data(), self->ws_.reason().reason.size()));
        } else if (!self->stopping_ && !self->closing_) {
          self->error_once("read: " + ec.message());
        }
        self->finish();
        return;
      }
      const auto now = Clock::now();
      const auto data = self->buffer_.cdata();
      if (self->ws_.got_text()) {
        self->on_text(std::string_view(static_cast<const char*>(data.data()), data.size()), now);
      } else {
        self->on_frame(static_cast<const uint8_t*>(data.data()), data.size(), now);
      }
      self->buffer_.consume(self->buffer_.size());
      self->do_read();
    });
  }

  void on_text(std::string_view text, Clock::time_point now) {
    try {
      const hp::ServerMessage m = hp::parse_server_message(text);
      if (const auto* w = std::get_if<hp::Welcome>(&m)) {
        record_.welcomed = true;
        record_.deadline_ms = w->deadline_ms;
        welcome_ = now;
        next_tick_ = now;
        tick();
      } else if (const auto* e = std::get_if<hp::ErrorMessage>(&m)) {
        if (e->code == hp::ErrorCode::TooManySessions) {
          record_.refused = true;
          record_.refusal = e->message;
        }
        error_once(std::string(hp::error_name(e->code)));
        reported_ = true;
      }
    } catch (const std::exception& e) {
      error_once(std::string("bad server message: ") + e.what());
    }
  }

  void on_frame(const uint8_t* data, size_t size, Clock::time_point now) {
    try {
      const hp::FrameHeader h = hp::decode_frame_header(data, size);
      if (!record_.welcomed || now > end_) return;
      FrameRecord f;
      f.recv_s = seconds_since(welcome_, now);
      f.frame_ms = h.frame_ms;
      f.deadline_ms = h.deadline_ms;
      f.bytes = h.payload_size;
      f.traced_share = h.traced_share;
      f.flags = h.flags;
      if (auto it = sent_.find(h.camera_seq); it != sent_.end())
        f.latency_ms = std::chrono::duration<double, std::milli>(now - it->second).count();
      record_.frames.push_back(f);
    } catch (const std::exception& e) {
      error_once(std::string("bad frame: ") + e.what());
    }
  }

  void error(const std::string& what) {
    error_once(what);
    finish();
  }
  void error_once(const std::string& what) {
    if (reported_) return;  // an error message is followed by its close: count it once
    record_.errors.push_back(what);
  }
  void finish() {
    if (record_.welcomed && record_.active_s == 0.0)
      record_.active_s = seconds_since(welcome_, std::min(Clock::now(), end_));
  }

  struct Out {
    bool close;
    std::string text;
  };
  websocket::stream<beast::tcp_stream> ws_;
  net::steady_timer timer_;
  const LoadOptions& options_;
  tcp::resolver::results_type endpoints_;
  Clock::time_point end_;
  Clock::time_point welcome_{}, next_tick_{};
  beast::flat_buffer buffer_;
  std::deque<Out> queue_;
  std::map<uint64_t, Clock::time_point> sent_;
  uint64_t seq_ = 0;
  bool open_ = false, writing_ = false, stopping_ = false, closing_ = false, reported_ = false;
  SessionRecord record_;
};

}  // namespace

std::vector<SessionRecord> run_load(const LoadOptions& options) {
  net::io_context ioc;
  tcp::resolver resolver(ioc);
  beast::error_code ec;
  auto endpoints = resolver.resolve(options.url.host, options.url.port, ec);
  if (ec) throw std::runtime_error("cannot resolve " + options.url.host + ": " + ec.message());
  const auto start = Clock::now();
  const auto end = start + std::chrono::microseconds(int64_t(options.duration_s * 1e6));
  std::vector<std::shared_ptr<LoadSession>> sessions;
  for (int i = 0; i < options.sessions; ++i) {
    sessions.push_back(std::make_shared<LoadSession>(ioc, options, i, endpoints, end));
    sessions.back()->start();
  }
  net::steady_timer stop_timer(ioc);
  stop_timer.expires_at(end);
  stop_timer.async_wait([&](beast::error_code) {
    for (auto& s : sessions) s->stop();
  });
  // Two network threads: one would add its own queueing to the latency it measures.
  std::thread helper([&] { ioc.run(); });
  ioc.run_for(std::chrono::microseconds(int64_t(options.duration_s * 1e6)) + std::chrono::seconds(10));
  ioc.stop();
  helper.join();
  std::vector<SessionRecord> out;
  for (auto& s : sessions) {
    SessionRecord r = s->record();
    if (r.welcomed && r.active_s == 0.0) r.active_s = options.duration_s;
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace hardline::client
