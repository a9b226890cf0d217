// Every use of Boost.Beast/Asio in the server lives in this file (TOOLCHAIN.md "Build cost":
// each translation unit with Beast costs a minute of the 2-core build), so the listener, the
// HTTP and WebSocket connections and the router share it; what needs no Beast is apart
// (job_pool, request_target, service_error, origin_policy, auth).
#include "http_server.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <limits>
#include <utility>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include "auth.h"
#include "job_pool.h"
#include "request_target.h"
#include "origin_policy.h"
#include "service_error.h"
#include "static_files.h"
#include "protocol/errors.h"
#include "protocol/messages.h"
#include "common/threads.h"

namespace hardline {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
namespace hp = protocol;
using hp::ErrorCode;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

namespace {

constexpr const char* kServerName = "hardline/0.1";

std::string_view sv(beast::string_view s) { return {s.data(), s.size()}; }

std::string dump(const nlohmann::json& j) { return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace); }

// The key a client's connections and wrong tokens are counted under: its IPv4 address, or
// its IPv6 /64 (one host is handed a whole /64, and would otherwise have 2^64 keys).
std::string client_key(const tcp::endpoint& peer) {
  net::ip::address a = peer.address();
  if (a.is_v6() && a.to_v6().is_v4_mapped()) a = net::ip::make_address_v4(net::ip::v4_mapped, a.to_v6());
  if (a.is_v4()) return a.to_string();
  net::ip::address_v6::bytes_type b = a.to_v6().to_bytes();
  std::fill(b.begin() + 8, b.end(), 0);
  return net::ip::address_v6(b).to_string() + "/64";
}

// The client a trusted reverse proxy names in X-Forwarded-For: its last entry, the address
// the proxy itself saw (PROTOCOL.md "Security"); nullopt when there is none usable.
std::optional<std::string> forwarded_client(beast::string_view header) {
  std::string_view last(header.data(), header.size());
  if (const size_t comma = last.rfind(','); comma != std::string_view::npos) last.remove_prefix(comma + 1);
  while (!last.empty() && (last.front() == ' ' || last.front() == '\t')) last.remove_prefix(1);
  while (!last.empty() && (last.back() == ' ' || last.back() == '\t')) last.remove_suffix(1);
  beast::error_code ec;
  const net::ip::address a = net::ip::make_address(std::string(last), ec);
  if (ec) return std::nullopt;
  return client_key(tcp::endpoint(a, 0));
}

int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

class ServerCore;

// A WebSocket session's transport: an ordered queue of outgoing messages, one write at a time.
class WsConnection final : public SessionTransport, public std::enable_shared_from_this<WsConnection> {
 public:
  // `counted`: the key its connection is counted under (empty: not counted, a trusted
  // proxy's); `client`: whom its wrong tokens count against.
  WsConnection(tcp::socket&& socket, ServerCore& core, uint64_t id, std::string counted, std::string client)
      : ws_(std::move(socket)), core_(core), id_(id), counted_(std::move(counted)), client_(std::move(client)),
        hello_timer_(ws_.get_executor()) {}
  ~WsConnection() override;
  void run(Request req, bool authorized);
  void shutdown() {
    if (auto s = session()) s->shutdown();
  }
  // The connection and its session hold each other until the socket ends (finish()); when
  // the server stops first, this lets go of the session so neither outlives the other.
  void detach_session() {
    std::shared_ptr<Session> s;
    std::lock_guard lock(session_mutex_);
    s.swap(session_);
  }

  void send_text(std::string text) override {
    auto data = std::make_shared<std::string>(std::move(text));
    net::post(ws_.get_executor(), [self = shared_from_this(), data] {
      self->queue_.push_back(Out{false, false, data, {}, 0, {}});
      self->pump();
    });
  }
  void send_frame(std::vector<uint8_t> bytes, std::function<void(bool)> done) override {
    auto data = std::make_shared<std::string>(bytes.begin(), bytes.end());
    net::post(ws_.get_executor(), [self = shared_from_this(), data, done = std::move(done)]() mutable {
      self->queue_.push_back(Out{true, false, data, std::move(done), 0, {}});
      self->pump();
    });
  }
  void close(int code, std::string reason) override {
    net::post(ws_.get_executor(), [self = shared_from_this(), code, reason] {
      self->queue_.push_back(Out{false, true, nullptr, {}, code, reason});
      self->pump();
    });
  }

 private:
  struct Out {
    bool binary;
    bool close;
    std::shared_ptr<std::string> data;
    std::function<void(bool)> done;
    int code;
    std::string reason;
  };
  std::shared_ptr<Session> session() {
    std::lock_guard lock(session_mutex_);
    return session_;
  }
  void do_read();
  void watch_for_hello();
  void pump();
  void drop_queue() {
    while (!queue_.empty()) {
      if (queue_.front().done) queue_.front().done(false);
      queue_.pop_front();
    }
  }
  void finish();

  websocket::stream<beast::tcp_stream> ws_;
  ServerCore& core_;
  uint64_t id_;
  std::string counted_, client_;  // ClientLimits keys (see the constructor)
  Request req_;
  beast::flat_buffer buffer_;
  std::deque<Out> queue_;
  bool writing_ = false;
  bool closed_ = false;  // a close was sent or the socket failed: no more writes
  bool finished_ = false;
  std::mutex session_mutex_;
  std::shared_ptr<Session> session_;
  net::steady_timer hello_timer_;
};

class HttpConnection;

class ServerCore {
 public:
  ServerCore(const ServerOptions& options, ServiceContext& ctx)
      : options_(options), ctx_(ctx), ioc_(std::max(1, options.io_threads)), acceptor_(ioc_),
        signals_(ioc_, SIGINT, SIGTERM), jobs_(std::max(1, options.job_threads), options.max_pending_jobs),
        still_jobs_(std::max(1, options.still_threads), options.max_pending_stills),
        shutdown_timer_(ioc_) {
    for (const std::string& p : options.trusted_proxies) {
      beast::error_code ec;
      trusted_proxies_.push_back(net::ip::make_address(p, ec));
      if (ec) throw std::runtime_error("--trusted-proxy: '" + p + "' is not an IP address");
    }
  }

  int run();
  const ServerOptions& options() const { return options_; }
  ServiceContext& ctx() { return ctx_; }
  JobPool& jobs() { return jobs_; }
  JobPool& still_jobs() { return still_jobs_; }
  const OriginPolicy& policy() const { return policy_; }
  std::atomic<size_t>& connections() { return connections_; }
  uint64_t next_session_id() { return ++session_ids_; }
  bool trusted_proxy(net::ip::address a) const {
    if (a.is_v6() && a.to_v6().is_v4_mapped()) a = net::ip::make_address_v4(net::ip::v4_mapped, a.to_v6());
    return std::find(trusted_proxies_.begin(), trusted_proxies_.end(), a) != trusted_proxies_.end();
  }

  void add_ws(uint64_t id, const std::shared_ptr<WsConnection>& ws) {
    std::lock_guard lock(ws_mutex_);
    ws_[id] = ws;
  }
  void remove_ws(uint64_t id) {
    std::lock_guard lock(ws_mutex_);
    ws_.erase(id);
  }
  size_t ws_count() {
    std::lock_guard lock(ws_mutex_);
    return ws_.size();
  }

 private:
  void do_accept();
  void begin_shutdown();
  void wait_for_session_threads();
  void poll_shutdown(std::chrono::steady_clock::time_point until);

  ServerOptions options_;
  ServiceContext& ctx_;
  // Before ioc_: the io_context's destructor destroys the handlers that own the last
  // connections, whose destructors count themselves out here.
  std::atomic<size_t> connections_{0};
  net::io_context ioc_;
  tcp::acceptor acceptor_;
  net::signal_set signals_;
  JobPool jobs_;
  JobPool still_jobs_;  // stills apart from uploads: a long load never holds a still back
  OriginPolicy policy_;  // set once bound, read by every connection
  net::steady_timer shutdown_timer_;
  std::atomic<uint64_t> session_ids_{0};
  std::mutex ws_mutex_;
  std::map<uint64_t, std::weak_ptr<WsConnection>> ws_;
  std::vector<net::ip::address> trusted_proxies_;
};

WsConnection::~WsConnection() {
  core_.connections()--;
  if (!counted_.empty()) core_.ctx().clients.disconnect(counted_);
}

void WsConnection::run(Request req, bool authorized) {
  req_ = std::move(req);
  auto session = std::make_shared<Session>(core_.ctx(), shared_from_this(), id_, authorized, client_);
  {
    std::lock_guard lock(session_mutex_);
    session_ = session;
  }
  core_.add_ws(id_, shared_from_this());
  beast::get_lowest_layer(ws_).expires_never();
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws_.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, kServerName); }));
  // The protocol limit is checked by the parser (an error message, close 4009); far larger
  // messages are cut off by Beast itself (close 1009) before they take memory.
  ws_.read_message_max(core_.ctx().limits.max_message_bytes * 16);
  ws_.async_accept(req_, [self = shared_from_this()](beast::error_code ec) {
    if (ec) return self->finish();
    if (auto s = self->session()) s->start();
    self->watch_for_hello();
    self->do_read();
  });
}

// A connection that has not sent a valid hello by then is closed: an idle socket holds no
// slot, but it holds a descriptor and a connection of --max-connections.
void WsConnection::watch_for_hello() {
  hello_timer_.expires_after(std::chrono::milliseconds(int64_t(core_.options().hello_timeout_s * 1000.0)));
  hello_timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
    if (ec) return;
    auto s = self->session();
    if (s && !s->welcomed())
      s->on_transport_error(ErrorCode::UnexpectedMessage, "no hello within " +
                                                              std::to_string(self->core_.options().hello_timeout_s) +
                                                              " s of the upgrade");
  });
}

void WsConnection::do_read() {
  ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, size_t bytes) {
    if (ec) return self->finish();
    auto s = self->session();
    if (s) {
      if (self->ws_.got_text()) {
        const auto data = self->buffer_.cdata();
        s->on_text(std::string_view(static_cast<const char*>(data.data()), data.size()));
      } else {
        s->on_binary(bytes);
      }
    }
    self->buffer_.consume(self->buffer_.size());
    self->do_read();
  });
}

void WsConnection::pump() {
  if (writing_ || queue_.empty()) return;
  if (closed_) return drop_queue();
  Out& out = queue_.front();
  writing_ = true;
  if (out.close) {
    closed_ = true;
    websocket::close_reason reason(static_cast<websocket::close_code>(out.code), out.reason);
    ws_.async_close(reason, [self = shared_from_this()](beast::error_code) {
      self->writing_ = false;
      self->drop_queue();
    });
    return;
  }
  ws_.binary(out.binary);
  ws_.async_write(net::buffer(*out.data), [self = shared_from_this()](beast::error_code ec, size_t) {
    self->writing_ = false;
    if (!self->queue_.empty()) {
      if (self->queue_.front().done) self->queue_.front().done(!ec);
      self->queue_.pop_front();
    }
    if (ec) {
      self->closed_ = true;
      self->drop_queue();
      return;
    }
    self->pump();
  });
}

void WsConnection::finish() {
  if (finished_) return;
  finished_ = true;
  closed_ = true;
  hello_timer_.cancel();
  if (!writing_) drop_queue();  // a write in progress completes (with an error) and drops the rest
  std::shared_ptr<Session> s;
  {
    std::lock_guard lock(session_mutex_);
    s.swap(session_);
  }
  if (s) s->on_peer_gone();
  core_.remove_ws(id_);
}

// One HTTP connection: requests in order, keep-alive, upgrade to a WebSocket session.
class HttpConnection final : public std::enable_shared_from_this<HttpConnection> {
 public:
  // `peer`: client_key() of the socket's peer; `via_proxy`: the peer is a --trusted-proxy,
  // whose connections are not counted and whose X-Forwarded-For names the client.
  HttpConnection(tcp::socket&& socket, ServerCore& core, std::string peer, bool via_proxy)
      : stream_(std::move(socket)), core_(core), peer_(std::move(peer)), via_proxy_(via_proxy), client_(peer_) {}
  ~HttpConnection() {
    abandon_upload();  // the server stopped mid-body
    if (upgraded_) return;  // the WsConnection gives the connection back
    core_.connections()--;
    if (!via_proxy_) core_.ctx().clients.disconnect(peer_);
  }
  void run() { do_read(); }

 private:
  void do_read() {
    parser_.emplace();
    parser_->header_limit(16 * 1024);
    // No limit while the header is read (Beast would fail the header on a large Content-Length
    // without a response); the endpoint's limit is set, and checked, once the header is in.
    parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read_header(stream_, buffer_, *parser_, [self = shared_from_this()](beast::error_code ec, size_t) {
      if (ec) return self->close();
      self->arrival_ns_ = steady_now_ns();  // a still's deadline counts from here
      self->head_ = self->parser_->get().method() == http::verb::head;
      const RequestTarget t = split_target(sv(self->parser_->get().target()));
      // Before any body byte is read (and before a 100 Continue): a foreign Host or Origin,
      // then a missing or wrong token, so a stranger's upload costs nothing.
      if (auto refusal = self->refuse_from_header(self->parser_->get(), t)) {
        self->keep_alive_ = false;
        self->lingering_ = self->parser_->content_length().value_or(0) > 0 || self->parser_->chunked();
        return self->send(std::move(*refusal));
      }
      const bool upload = t.path == "/api/scenes" && self->parser_->get().method() == http::verb::post;
      const uint64_t limit = upload ? core_upload_limit(self->core_) : self->core_.ctx().limits.max_message_bytes;
      if (auto length = self->parser_->content_length(); length && *length > limit)
        return self->refuse_body(ErrorCode::MessageTooLarge, "the request body of " + std::to_string(*length) +
                                                                 " bytes is over the limit of " + std::to_string(limit));
      if (upload) return self->start_upload(t, limit);
      self->parser_->body_limit(limit);
      self->continue_then([self] {
        http::async_read(self->stream_, self->buffer_, *self->parser_,
                         [self](beast::error_code ec2, size_t) { self->on_read(ec2); });
      });
    });
  }
  static uint64_t core_upload_limit(ServerCore& core) { return core.options().max_upload_bytes; }

  // An answer before the body is read: the connection cannot go on after it.
  void refuse_body(ErrorCode code, const std::string& message) {
    keep_alive_ = false;
    lingering_ = true;
    send(error_response(code, message));
  }

  // curl and others wait for "100 Continue" before sending a large body.
  template <typename ReadBody>
  void continue_then(ReadBody read_body) {
    auto expect = parser_->get().find(http::field::expect);
    if (expect == parser_->get().end() || !beast::iequals(expect->value(), "100-continue")) return read_body();
    auto cont = std::make_shared<http::response<http::empty_body>>(http::status::continue_, 11);
    http::async_write(stream_, *cont, [self = shared_from_this(), cont, read_body](beast::error_code ec, size_t) {
      if (ec) return self->close();
      read_body();
    });
  }

  // An upload's body goes straight to a file in the scenes folder under a reserved name, the
  // size limit enforced as it streams (chunked bodies too): an upload costs a buffer of
  // memory, not its size, and no lock is held while it arrives.
  void start_upload(const RequestTarget& t, uint64_t limit) {
    const auto type = parser_->get().find(http::field::content_type);
    beast::string_view media = type == parser_->get().end() ? beast::string_view() : type->value();
    media = media.substr(0, media.find(';'));
    while (!media.empty() && (media.back() == ' ' || media.back() == '\t')) media.remove_suffix(1);
    // A form's types are ones a page on any site may POST without asking (CORS "simple").
    if (media.empty() || beast::iequals(media, "text/plain") || beast::iequals(media, "application/x-www-form-urlencoded") ||
        beast::iequals(media, "multipart/form-data"))
      return refuse_body(ErrorCode::InvalidField,
                         "an upload needs Content-Type: application/octet-stream (or the format's model/* type)");
    const auto query = [&](const char* key) { return t.query.count(key) ? t.query.at(key) : std::string(); };
    try {
      upload_ = core_.ctx().scenes.begin_upload(query("name"), query("format"));
    } catch (const hp::ProtocolError& e) {
      return refuse_body(e.code(), e.what());
    }
    upload_parser_.emplace(std::move(*parser_));
    upload_parser_->body_limit(limit);
    beast::error_code ec;
    upload_parser_->get().body().open(upload_->part_path.c_str(), beast::file_mode::write_new, ec);
    if (ec) {
      abandon_upload();
      return refuse_body(ErrorCode::Internal, "cannot write the upload");
    }
    stream_.expires_after(std::chrono::seconds(300));
    continue_then([self = shared_from_this()] {
      http::async_read(self->stream_, self->buffer_, *self->upload_parser_,
                       [self](beast::error_code ec2, size_t) { self->on_upload_read(ec2); });
    });
  }

  void on_upload_read(beast::error_code ec) {
    beast::error_code ignored;
    upload_parser_->get().body().file().close(ignored);
    keep_alive_ = upload_parser_->get().keep_alive();
    const uint64_t bytes = upload_parser_->get().body().size();
    if (ec) {
      abandon_upload();
      if (ec == http::error::body_limit) return refuse_body(ErrorCode::MessageTooLarge, "the upload is over the limit");
      return close();
    }
    const SceneRegistry::UploadTicket ticket = *upload_;
    upload_.reset();
    upload_parser_.reset();
    try {
      const SceneListing l = core_.ctx().scenes.finish_upload(ticket, bytes);
      send(json_response(http::status::accepted, listing_json(l)));
    } catch (const hp::ProtocolError& e) {
      send(error_response(e.code(), e.what()));
    }
  }

  void abandon_upload() {
    if (!upload_) return;
    if (upload_parser_) {
      beast::error_code ignored;
      upload_parser_->get().body().file().close(ignored);
    }
    core_.ctx().scenes.abandon_upload(*upload_);
    upload_.reset();
  }

  void on_read(beast::error_code ec) {
    if (ec == http::error::body_limit) {
      keep_alive_ = false;
      lingering_ = true;
      return send(error_response(ErrorCode::MessageTooLarge, "the request body is over the limit"));
    }
    if (ec) return close();
    handle(parser_->release());
  }

  // `extra`: more fields of the error object (deadline_too_short's least_deadline_ms).
  Response error_response(ErrorCode code, const std::string& message, const nlohmann::json& extra = nullptr) {
    Response res{static_cast<http::status>(hp::http_status(code)), 11};
    res.set(http::field::content_type, "application/json");
    if (code == ErrorCode::Unauthorized) res.set(http::field::www_authenticate, "Bearer");
    nlohmann::json error{{"code", std::string(hp::error_name(code))}, {"message", message}};
    if (extra.is_object()) error.update(extra);
    res.body() = dump({{"error", error}});
    return res;
  }
  Response json_response(http::status status, const nlohmann::json& body) {
    Response res{status, 11};
    res.set(http::field::content_type, "application/json");
    res.body() = dump(body);
    return res;
  }

  // A Host this server is not reached by (DNS rebinding), a browser Origin that is not its
  // own on a WebSocket upgrade or a state-changing request, or a token missing or wrong on an
  // endpoint that needs one (a WebSocket without the header may still authenticate in its
  // hello, and carries no body).
  std::optional<Response> refuse_from_header(const Request& req, const RequestTarget& t) {
    const OriginPolicy& policy = core_.policy();
    const auto host = req.find(http::field::host);
    if (host == req.end() || !policy.host_allowed(sv(host->value())))
      return error_response(ErrorCode::Forbidden, "this server is not reached by that Host; see --public-host");
    const auto method = req.method();
    const bool changes = method != http::verb::get && method != http::verb::head && method != http::verb::options;
    const auto origin = req.find(http::field::origin);
    if ((changes || websocket::is_upgrade(req)) && origin != req.end() &&
        !policy.origin_allowed(sv(origin->value()), sv(host->value())))
      return error_response(ErrorCode::Forbidden, "requests from that Origin are not allowed; see --allow-origin");
    const bool open = t.path == "/healthz" || t.path == "/" || t.path.rfind("/web/", 0) == 0;
    const bool hello_auth = t.path == "/api/stream" && websocket::is_upgrade(req) &&
                            req.find(http::field::authorization) == req.end();
    client_ = peer_;
    if (via_proxy_)
      if (const auto forwarded = req.find("X-Forwarded-For"); forwarded != req.end())
        client_ = forwarded_client(forwarded->value()).value_or(peer_);
    if (open || hello_auth || !core_.ctx().token) return std::nullopt;
    // After too many wrong tokens, every request that needs one is refused until the lockout
    // ends, the right token included: a right guess must not be told apart from a wrong one.
    ClientLimits& clients = core_.ctx().clients;
    if (const auto wait_s = clients.lockout_s(client_, steady_now_ns())) {
      Response res = error_response(ErrorCode::RateLimited, "too many wrong tokens from this address; retry in " +
                                                                std::to_string(*wait_s) + " s");
      res.set(http::field::retry_after, std::to_string(*wait_s));
      return res;
    }
    if (authorized(req)) return std::nullopt;
    if (req.find(http::field::authorization) != req.end()) clients.token_failed(client_, steady_now_ns());
    return error_response(ErrorCode::Unauthorized, "a bearer token is required");
  }

  bool authorized(const Request& req) const {
    const auto& token = core_.ctx().token;
    if (!token) return true;
    auto it = req.find(http::field::authorization);
    if (it == req.end()) return false;
    auto given = bearer_token(std::string_view(it->value().data(), it->value().size()));
    return given && token_equal(*given, *token);
  }

  void handle(Request req) {
    ServiceContext& ctx = core_.ctx();
    keep_alive_ = req.keep_alive();
    const RequestTarget t = split_target(sv(req.target()));
    const auto method = req.method();
    if (t.path == "/healthz") {
      if (method != http::verb::get && method != http::verb::head)
        return send(error_response(ErrorCode::MethodNotAllowed, "GET /healthz"));
      return send(json_response(ctx.stopping ? http::status::service_unavailable : http::status::ok,
                                {{"status", ctx.stopping ? "stopping" : "ok"}}));
    }
    // The browser viewer (client/web, compiled in): no token, so a browser can open it; the
    // viewer sends the token itself (Authorization on fetch, hello.token on the WebSocket).
    if (t.path == "/" || t.path.rfind("/web/", 0) == 0) {
      if (method != http::verb::get && method != http::verb::head)
        return send(error_response(ErrorCode::MethodNotAllowed, "GET " + t.path));
      const auto file = find_static_file(t.path);
      if (!file) return send(error_response(ErrorCode::NotFound, "no file " + t.path));
      Response res{http::status::ok, 11};
      res.set(http::field::content_type, beast::string_view(file->content_type.data(), file->content_type.size()));
      res.set(http::field::cache_control, "no-cache");
      res.set("X-Content-Type-Options", "nosniff");
      res.set("Content-Security-Policy",
              "default-src 'self'; img-src 'self' blob: data:; connect-src 'self' ws: wss:; frame-ancestors 'none'");
      res.body().assign(file->body.data(), file->body.size());
      if (method == http::verb::head) {
        res.prepare_payload();
        res.body().clear();
        return send_head(std::move(res));
      }
      return send(std::move(res));
    }
    const bool known = t.path == "/api/scenes" || t.path.rfind("/api/scenes/", 0) == 0 || t.path == "/api/render" ||
                       t.path == "/api/stream" || t.path == "/metrics";
    if (!known) return send(error_response(ErrorCode::NotFound, "no endpoint " + t.path));
    if (t.path == "/api/stream") {
      if (!websocket::is_upgrade(req))
        return send(error_response(ErrorCode::UnexpectedMessage, "GET /api/stream is a WebSocket endpoint"));
      if (ctx.stopping) return send(error_response(ErrorCode::ShuttingDown, "the server is stopping"));
      upgraded_ = true;  // the WsConnection takes over the connection count
      const bool by_header = authorized(req);
      auto ws = std::make_shared<WsConnection>(stream_.release_socket(), core_, core_.next_session_id(),
                                               via_proxy_ ? std::string() : peer_, client_);
      ws->run(std::move(req), by_header);
      return;
    }
    if (t.path == "/metrics") {
      if (method != http::verb::get) return send(error_response(ErrorCode::MethodNotAllowed, "GET /metrics"));
      Response res{http::status::ok, 11};
      res.set(http::field::content_type, "text/plain; version=0.0.4");
      res.body() = ctx.metrics.prometheus(ctx.scenes.list());
      return send(std::move(res));
    }
    if (t.path == "/api/scenes") {
      // POST streams to disk before handle() is reached (start_upload).
      if (method == http::verb::get) return send(json_response(http::status::ok, scenes_json()));
      return send(error_response(ErrorCode::MethodNotAllowed, "GET or POST /api/scenes"));
    }
    if (t.path.rfind("/api/scenes/", 0) == 0) {
      if (method != http::verb::delete_) return send(error_response(ErrorCode::MethodNotAllowed, "DELETE " + t.path));
      try {
        const std::string name = percent_decode(t.path.substr(std::strlen("/api/scenes/")));
        ctx.scenes.remove(name);
        return send(json_response(http::status::ok, {{"deleted", name}}));
      } catch (const hp::ProtocolError& e) {
        return send(error_response(e.code(), e.what()));
      }
    }
    // /api/render
    if (method != http::verb::post) return send(error_response(ErrorCode::MethodNotAllowed, "POST /api/render"));
    // delivery_ is written on the job's thread; run_job's post orders that before send().
    return run_job([self = shared_from_this(), &ctx, body = std::move(req.body()), arrival = arrival_ns_]() -> Response {
      return render_still(ctx, body, arrival, self->delivery_);
    }, core_.still_jobs());
  }

  static nlohmann::json listing_json(const SceneListing& l) {
    nlohmann::json j{{"name", l.name},         {"origin", l.origin},       {"state", l.state},
                     {"step", l.step},         {"features", l.features},   {"triangles", l.triangles},
                     {"bytes", l.bytes},       {"load_ms", l.load_ms}};
    if (!l.error.empty()) j["error"] = l.error;
    return j;
  }
  nlohmann::json scenes_json() {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& l : core_.ctx().scenes.list()) list.push_back(listing_json(l));
    return {{"scenes", list}};
  }

  // A still with a deadline whose answer is on its way: when its frame was done, and in which
  // encoding (StillDelivery learns the time to its last byte written).
  struct Delivery {
    int64_t done_ns;
    bool png;
  };

  // `arrival_ns`: when the request's header was read (steady clock), which the deadline and
  // the frame time count from, so time queued before the renderer is not hidden. A still with
  // a deadline sets `delivery`, for StillDelivery to time its answer.
  static Response render_still(ServiceContext& ctx, const std::string& body, int64_t arrival_ns,
                               std::optional<Delivery>& delivery) {
    const hp::RenderRequest r = hp::parse_render_request(body, ctx.limits);
    auto scene = ctx.scenes.get(r.scene);
    ServiceRequest req;
    req.scene = scene;
    req.camera = to_engine_camera(r.camera.value_or(hp::OrbitCamera{}), *scene->scene);
    req.width = r.width;
    req.height = r.height;
    req.deadline_ms = r.deadline_ms.value_or(0.0);
    req.mode = r.deadline_ms ? FrameMode::Deadline : FrameMode::Full;
    req.settings = r.settings;
    req.settings.encoding = r.format;
    req.arrival_ns = arrival_ns;
    const bool png = r.format == hp::Encoding::Png;
    if (r.deadline_ms) req.delivery_ms = ctx.still_delivery.reserve_ms(png);
    if (!r.settings.shading && !r.deadline_ms) req.settings.shading = "scivis";  // a still: the full look
    ServiceFrame f = ctx.renderer.render_still(req);
    const double frame_ms = double(steady_now_ns() - arrival_ns) / 1e6;
    const bool late = r.deadline_ms && frame_ms > *r.deadline_ms;
    ctx.metrics.frame(false, frame_ms, late, f.stats.rays, f.bytes.size());
    Response res{http::status::ok, 11};
    res.set(http::field::content_type, f.encoding == hp::Encoding::Png ? "image/png" : "image/jpeg");
    res.set("X-Hardline-Frame-Ms", std::to_string(frame_ms));
    res.set("X-Hardline-Trace-Ms", std::to_string(f.stats.trace_ms));
    res.set("X-Hardline-Encode-Ms", std::to_string(f.stats.display_encode_ms));
    res.set("X-Hardline-Traced-Share", std::to_string(f.stats.traced_share));
    res.set("X-Hardline-Rays", std::to_string(f.stats.rays));
    res.set("X-Hardline-Mode", f.stats.mode);
    res.set("X-Hardline-Width", std::to_string(f.width));
    res.set("X-Hardline-Height", std::to_string(f.height));
    if (r.deadline_ms) {
      res.set("X-Hardline-Deadline-Ms", std::to_string(*r.deadline_ms));
      res.set("X-Hardline-Within-Deadline", late ? "false" : "true");
    }
    res.body().assign(f.bytes.begin(), f.bytes.end());
    if (r.deadline_ms) delivery = Delivery{steady_now_ns(), png};
    return res;
  }

  // Runs `job` on the pool and sends its response (or its error) from the network thread.
  template <typename Job>
  void run_job(Job job, JobPool& pool) {
    auto self = shared_from_this();
    auto task = [self, job = std::move(job)]() mutable {
      Response res;
      try {
        res = job();
      } catch (...) {
        const ServiceError error = service_error_of(std::current_exception());
        res = self->error_response(error.code, error.message, error.extra);
        if (error.code == ErrorCode::Overloaded) res.set(http::field::retry_after, "1");
      }
      net::post(self->stream_.get_executor(), [self, res = std::move(res)]() mutable { self->send(std::move(res)); });
    };
    if (core_.ctx().stopping) return send(error_response(ErrorCode::ShuttingDown, "the server is stopping"));
    if (!pool.submit(std::move(task))) {
      Response res = error_response(ErrorCode::Overloaded, "too many requests in progress; retry later");
      res.set(http::field::retry_after, "1");
      send(std::move(res));
    }
  }

  void send(Response res) {
    if (head_) {  // whatever the answer, a HEAD gets its headers only
      res.prepare_payload();
      res.body().clear();
      return send_head(std::move(res));
    }
    res.set(http::field::server, kServerName);
    if (core_.ctx().stopping) keep_alive_ = false;
    res.keep_alive(keep_alive_);
    res.prepare_payload();
    core_.ctx().metrics.http_request(res.result_int());
    auto sp = std::make_shared<Response>(std::move(res));
    stream_.expires_after(std::chrono::seconds(60));
    http::async_write(stream_, *sp, [self = shared_from_this(), sp, delivery = std::exchange(delivery_, std::nullopt)](
                                        beast::error_code ec, size_t) {
      if (!ec && delivery) self->core_.ctx().still_delivery.record(delivery->png, steady_now_ns() - delivery->done_ns);
      if (ec || !self->keep_alive_) return self->close();
      self->do_read();
    });
  }

  // A HEAD response: the headers of the GET (Content-Length included), no body.
  void send_head(Response res) {
    res.set(http::field::server, kServerName);
    if (core_.ctx().stopping) keep_alive_ = false;
    res.keep_alive(keep_alive_);
    core_.ctx().metrics.http_request(res.result_int());
    auto sp = std::make_shared<Response>(std::move(res));
    auto sr = std::make_shared<http::response_serializer<http::string_body>>(*sp);
    sr->split(true);
    stream_.expires_after(std::chrono::seconds(60));
    http::async_write_header(stream_, *sr, [self = shared_from_this(), sp, sr](beast::error_code ec, size_t) {
      if (ec || !self->keep_alive_) return self->close();
      self->do_read();
    });
  }

  void close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    if (!lingering_) return;
    stream_.expires_after(std::chrono::seconds(5));  // once: a 1-byte trickle does not extend it
    linger();
  }
  // After refusing a body we did not read: drain what the peer still sends (up to 64 MiB,
  // 5 s in all), so closing does not reset the connection before it reads the refusal.
  void linger() {
    auto buf = std::make_shared<std::array<char, 16384>>();
    stream_.async_read_some(net::buffer(*buf), [self = shared_from_this(), buf](beast::error_code ec, size_t n) {
      self->drained_ += n;
      if (!ec && self->drained_ < (size_t(64) << 20)) self->linger();
    });
  }

  beast::tcp_stream stream_;
  ServerCore& core_;
  std::string peer_;    // client_key() of the socket's peer
  bool via_proxy_;      // the peer is a --trusted-proxy
  std::string client_;  // whom the current request's token counts against (refuse_from_header)
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::optional<http::request_parser<http::file_body>> upload_parser_;  // an upload's body, to disk
  std::optional<SceneRegistry::UploadTicket> upload_;                    // its reserved name
  bool keep_alive_ = true;
  std::optional<Delivery> delivery_;
  bool upgraded_ = false;
  int64_t arrival_ns_ = 0;  // when the current request's header was read
  bool head_ = false;       // the current request is a HEAD: no body in any response
  bool lingering_ = false;  // a request body was refused unread
  size_t drained_ = 0;
};

int ServerCore::run() {
  tcp::endpoint endpoint;
  {
    tcp::resolver resolver(ioc_);
    beast::error_code ec;
    auto results = resolver.resolve(options_.host, std::to_string(options_.port), ec);
    if (ec || results.empty()) throw std::runtime_error("--listen " + options_.host + ": " + ec.message());
    endpoint = results.begin()->endpoint();
  }
  beast::error_code ec;
  acceptor_.open(endpoint.protocol(), ec);
  if (!ec) acceptor_.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acceptor_.bind(endpoint, ec);
  if (!ec) acceptor_.listen(net::socket_base::max_listen_connections, ec);
  if (ec)
    throw std::runtime_error("cannot listen on " + options_.host + ":" + std::to_string(options_.port) + ": " +
                             ec.message());
  const auto bound = acceptor_.local_endpoint();
  if (!bound.address().is_loopback() && !ctx_.token) {  // by the address bound, not the name given
    std::fprintf(stderr, "serve: listening on %s (bound to %s, not loopback) needs --token-file\n",
                 options_.host.c_str(), bound.address().to_string().c_str());
    return 2;
  }
  policy_.port = bound.port();
  policy_.loopback = bound.address().is_loopback();
  policy_.public_hosts = options_.public_hosts;
  policy_.allow_origins = options_.allow_origins;
  std::string host = bound.address().to_string();
  if (bound.address().is_v6()) host = "[" + host + "]";
  std::printf("listening on %s:%u\n", host.c_str(), unsigned(bound.port()));
  std::fflush(stdout);

  signals_.async_wait([this](beast::error_code ec2, int) {
    if (!ec2) begin_shutdown();
  });
  do_accept();
  std::vector<std::thread> threads;
  for (int i = 1; i < std::max(1, options_.io_threads); ++i)
    threads.emplace_back([this, i] {
      name_this_thread("hl-io-" + std::to_string(i));
      ioc_.run();
    });
  ioc_.run();
  for (auto& t : threads) t.join();
  jobs_.stop();
  still_jobs_.stop();
  wait_for_session_threads();
  std::vector<std::shared_ptr<WsConnection>> live;
  {
    std::lock_guard lock(ws_mutex_);
    for (auto& [id, weak] : ws_)
      if (auto ws = weak.lock()) live.push_back(ws);
  }
  for (auto& ws : live) ws->detach_session();
  return 0;
}

// A session's render thread may be the last to hold its connection, whose sockets belong to
// ioc_: the core (and ioc_) stay until every such thread is gone. One that a client stuck
// mid-frame keeps past the grace is not waited for: the process ends without unwinding.
void ServerCore::wait_for_session_threads() {
  std::unique_lock lock(ctx_.threads_mutex);
  const auto grace = std::chrono::milliseconds(int64_t(options_.shutdown_grace_s * 1000.0) + 10'000);
  if (ctx_.threads_cv.wait_for(lock, grace, [&] { return ctx_.live_threads == 0; })) return;
  std::fprintf(stderr, "serve: sessions did not stop in time\n");
  std::fflush(nullptr);
  std::_Exit(0);
}

void ServerCore::do_accept() {
  acceptor_.async_accept(net::make_strand(ioc_), [this](beast::error_code ec, tcp::socket socket) {
    if (ec) {
      if (!acceptor_.is_open()) return;  // shutting down
      return do_accept();
    }
    beast::error_code peer_ec;
    const tcp::endpoint peer_endpoint = socket.remote_endpoint(peer_ec);
    const std::string peer = peer_ec ? std::string() : client_key(peer_endpoint);
    const bool via_proxy = !peer_ec && trusted_proxy(peer_endpoint.address());
    // Closed unread: one peer holding its share of --max-connections-per-address (a trusted
    // proxy's clients are its to limit), or all of --max-connections taken.
    if (peer_ec || connections_.load() >= options_.max_connections || (!via_proxy && !ctx_.clients.connect(peer))) {
      beast::error_code ignored;
      socket.close(ignored);
    } else {
      ++connections_;
      // Camera updates are a few hundred bytes: without this, Nagle holds each one back until
      // the last frame's ACK, which Linux delays up to 40 ms.
      beast::error_code ignored;
      socket.set_option(tcp::no_delay(true), ignored);
      std::make_shared<HttpConnection>(std::move(socket), *this, peer, via_proxy)->run();
    }
    do_accept();
  });
}

void ServerCore::begin_shutdown() {
  if (ctx_.stopping.exchange(true)) return;
  if (!options_.quiet) std::fprintf(stderr, "serve: stopping (finishing frames in flight)\n");
  beast::error_code ec;
  acceptor_.close(ec);
  std::vector<std::shared_ptr<WsConnection>> live;
  {
    std::lock_guard lock(ws_mutex_);
    for (auto& [id, weak] : ws_)
      if (auto ws = weak.lock()) live.push_back(ws);
  }
  for (auto& ws : live) ws->shutdown();
  poll_shutdown(std::chrono::steady_clock::now() +
                std::chrono::milliseconds(int64_t(options_.shutdown_grace_s * 1000.0)));
}

void ServerCore::poll_shutdown(std::chrono::steady_clock::time_point until) {
  int threads;
  {
    std::lock_guard lock(ctx_.threads_mutex);
    threads = ctx_.live_threads;
  }
  if ((threads == 0 && ws_count() == 0 && jobs_.busy() == 0) || std::chrono::steady_clock::now() >= until) {
    ioc_.stop();
    return;
  }
  shutdown_timer_.expires_after(std::chrono::milliseconds(20));
  shutdown_timer_.async_wait([this, until](beast::error_code) { poll_shutdown(until); });
}

int run_http_server(const ServerOptions& options, ServiceContext& ctx) {
  ServerCore core(options, ctx);
  return core.run();
}

}  // namespace hardline
