// The Beast side of the server, after Boost.Beast's chat-multi example: a listener,
// one http_session per connection, one websocket_session per /api/v1/ws client, and a
// shared_state that knows every live session for an orderly shutdown. Each session
// runs on its own strand (the socket is accepted on one) and keeps itself alive by the
// shared_from_this() bound into each pending operation. Request handling is
// Router::handle, a plain function. Besides the webhooks' HTTP client
// (src/webhooks/http_post.cpp), this is the only file that includes Beast.
#include "navcal/server/server.hpp"

#include <spdlog/spdlog.h>

#include <atomic>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <stdexcept>
#include <thread>
#include <unordered_map>
#include <vector>

#include "navcal/server/auth.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/routes.hpp"
#include "navcal/server/version.hpp"
#include "navcal/server/ws_protocol.hpp"

namespace navcal::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using namespace std::chrono_literals;

namespace {

constexpr auto kHeaderTimeout = 30s;       // whole request must arrive within this
constexpr auto kWriteTimeout = 30s;        // a response must be taken within this
constexpr auto kDrainTimeout = 5s;         // reading what is left of a refused body
constexpr std::size_t kDrainMaxBytes = 16 * 1024 * 1024;
constexpr std::uint32_t kMaxHeaderBytes = 16 * 1024;
constexpr std::size_t kMaxWsMessageBytes = 64 * 1024;
constexpr auto kWsHandshakeTimeout = 10s;  // opening and closing handshakes
constexpr auto kWsIdleTimeout = 30s;       // a ping after 15 s of silence; closed after 30 s
constexpr auto kStopDeadline = 5s;

std::string server_header() { return "navcal/" + std::string(version()); }

// operation_aborted (we cancelled), closed (the peer closed properly), timeouts and
// resets are the normal ends of a connection: not worth more than a debug line.
void fail(beast::error_code ec, const char* what) {
  if (ec == net::error::operation_aborted || ec == websocket::error::closed) return;
  spdlog::debug("http: {}: {}", what, ec.message());
}

HttpRequest to_request(const http::request_header<>& h) {
  HttpRequest r;
  r.method = std::string(h.method_string());
  r.target = std::string(h.target());
  for (const auto& f : h) r.headers.emplace_back(std::string(f.name_string()), std::string(f.value()));
  return r;
}

// ---- shared_state ------------------------------------------------------------------
class Session {
 public:
  virtual ~Session() = default;
  /// Called from any thread: close on the session's own strand.
  virtual void shutdown() = 0;
};

class SharedState {
 public:
  SharedState(Router& r, EventBus& e) : router(r), events(e) {}

  Router& router;
  EventBus& events;
  std::atomic<bool> stopping{false};

  /// Registers first and then reports whether the server is stopping, so a session
  /// started during shutdown_all() is either in its copy or sees `stopping`.
  bool join(Session* s, std::weak_ptr<Session> w) {
    {
      std::lock_guard lk(m_);
      sessions_.emplace(s, std::move(w));
    }
    return stopping.load();
  }
  void leave(Session* s) {
    std::lock_guard lk(m_);
    sessions_.erase(s);
    if (sessions_.empty()) cv_.notify_all();
  }
  /// Weak pointers are copied under the lock and the sessions told outside it.
  void shutdown_all() {
    stopping = true;
    std::vector<std::weak_ptr<Session>> copy;
    {
      std::lock_guard lk(m_);
      for (auto& [p, w] : sessions_) copy.push_back(w);
    }
    for (auto& w : copy)
      if (auto s = w.lock()) s->shutdown();
  }
  /// Number of sessions left when the deadline passed (0 = all closed in time).
  std::size_t wait_empty(std::chrono::steady_clock::duration timeout) {
    std::unique_lock lk(m_);
    cv_.wait_for(lk, timeout, [&] { return sessions_.empty(); });
    return sessions_.size();
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  std::unordered_map<Session*, std::weak_ptr<Session>> sessions_;
};

// ---- websocket_session -----------------------------------------------------------------
class WebSocketSession : public Session, public std::enable_shared_from_this<WebSocketSession> {
 public:
  WebSocketSession(tcp::socket&& socket, std::shared_ptr<SharedState> state, Principal who)
      : ws_(std::move(socket)), state_(std::move(state)), who_(std::move(who)) {}

  ~WebSocketSession() override {
    if (subscription_ != 0) state_->events.unsubscribe(subscription_);
    state_->leave(this);
  }

  void run(http::request<http::string_body> req) {
    const bool stopping = state_->join(this, weak_from_this());
    websocket::stream_base::timeout t{};
    t.handshake_timeout = kWsHandshakeTimeout;
    t.idle_timeout = kWsIdleTimeout;
    t.keep_alive_pings = true;
    ws_.set_option(t);
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, server_header()); }));
    ws_.read_message_max(kMaxWsMessageBytes);
    if (stopping) return;  // the socket closes as this session is released
    net::dispatch(ws_.get_executor(), [self = shared_from_this(), req = std::move(req)] {
      self->ws_.async_accept(req, beast::bind_front_handler(&WebSocketSession::on_accept, self));
    });
  }

  void shutdown() override {
    net::post(ws_.get_executor(),
              [self = shared_from_this()] { self->close(websocket::close_code::going_away, "server shutting down"); });
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) return fail(ec, "websocket accept");
    // The bus calls this from the publisher's thread: filter there (cheap), queue here.
    std::weak_ptr<WebSocketSession> weak = shared_from_this();
    subscription_ = state_->events.subscribe([weak](const std::string& text) {
      if (auto self = weak.lock()) self->deliver(text);
    });
    enqueue(ws::hello_message(who_), false);
    if (state_->stopping) return close(websocket::close_code::going_away, "server shutting down");
    do_read();
  }

  void deliver(const std::string& text) {
    const unsigned topic = ws::topic_of_event(text);
    if (topic == 0 || (topics_.load() & topic) == 0) return;
    net::post(ws_.get_executor(), [self = shared_from_this(), text, sample = topic == ws::kSamples]() mutable {
      self->enqueue(std::move(text), sample);
    });
  }

  void do_read() { ws_.async_read(buffer_, beast::bind_front_handler(&WebSocketSession::on_read, shared_from_this())); }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec) return fail(ec, "websocket read");
    std::string reply;
    if (!ws_.got_text()) {
      reply = api_result_error("binary messages are not accepted; send JSON text");
    } else {
      auto r = ws::handle_client_message(beast::buffers_to_string(buffer_.data()), topics_.load());
      topics_ = r.topics;
      reply = std::move(r.reply);
    }
    buffer_.consume(buffer_.size());
    enqueue(std::move(reply), false);
    do_read();
  }

  static std::string api_result_error(const char* what) {
    return std::string(R"({"type":"result","id":null,"ok":false,"error":")") + what + "\"}";
  }

  // Bounded queue; the policy for slow clients is ws::Outbox's (drop oldest samples
  // first, close with 1008 when full of messages that must not be lost).
  void enqueue(std::string text, bool is_sample) {
    if (closing_) return;
    if (outbox_.push(std::move(text), is_sample) == ws::Outbox::Push::Overflow) {
      spdlog::warn("websocket: {} is not reading its messages ({} queued); closing with policy violation",
                   who_.name, outbox_.size());
      return close(websocket::close_code::policy_error, "client too slow: write queue full");
    }
    if (!writing_) do_write();
  }

  void do_write() {
    auto next = outbox_.pop();
    if (!next) return;
    current_ = std::move(*next);
    writing_ = true;
    ws_.text(true);
    ws_.async_write(net::buffer(current_),
                    beast::bind_front_handler(&WebSocketSession::on_write, shared_from_this()));
  }

  void on_write(beast::error_code ec, std::size_t) {
    writing_ = false;
    if (ec) return fail(ec, "websocket write");
    if (!closing_) do_write();
  }

  // Beast lets a close run while a write is pending (the close waits for it).
  void close(websocket::close_code code, const char* reason) {
    if (closing_ || !ws_.is_open()) return;
    closing_ = true;
    ws_.async_close(websocket::close_reason(code, reason),
                    [self = shared_from_this()](beast::error_code ec) { fail(ec, "websocket close"); });
  }

  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  std::shared_ptr<SharedState> state_;
  Principal who_;
  std::atomic<unsigned> topics_{ws::kDefaultTopics};  // read on the publisher's thread
  std::uint64_t subscription_ = 0;
  // Strand only:
  ws::Outbox outbox_;
  std::string current_;  // the message being written
  bool writing_ = false;
  bool closing_ = false;
};

// ---- http_session --------------------------------------------------------------------------
class HttpSession : public Session, public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& socket, std::shared_ptr<SharedState> state)
      : stream_(std::move(socket)), state_(std::move(state)) {}

  ~HttpSession() override { state_->leave(this); }

  void run() {
    if (state_->join(this, weak_from_this())) return;
    net::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::do_read, shared_from_this()));
  }

  void shutdown() override {
    net::post(stream_.get_executor(), [self = shared_from_this()] {
      // Idle between requests: close now. A request being written ends with
      // Connection: close because `stopping` is set.
      if (self->reading_) {
        beast::error_code ec;
        self->stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
        self->stream_.socket().close(ec);
      }
    });
  }

 private:
  void do_read() {
    if (state_->stopping) return do_close();
    parser_.emplace();
    parser_->header_limit(kMaxHeaderBytes);
    // The parser checks a Content-Length against this when the header ends; the
    // target's own cap is applied in on_header.
    const auto& cfg = state_->router.config();
    parser_->body_limit(std::max(cfg.max_body_bytes, cfg.max_upload_bytes));
    stream_.expires_after(kHeaderTimeout);
    reading_ = true;
    // The header first: the body's cap depends on the target (a road-log upload takes more).
    http::async_read_header(stream_, buffer_, *parser_,
                            beast::bind_front_handler(&HttpSession::on_header, shared_from_this()));
  }

  void on_header(beast::error_code ec, std::size_t n) {
    if (ec) return on_read(ec, n);
    const auto& h = parser_->get();
    // RFC 9112 6.1, 6.3, 3.2: a framing navcal cannot read safely is refused and
    // the connection closed, so that nothing after it is taken for a request of
    // its own (a body read as empty and "smuggled" as the next request).
    if (auto refusal = framing_refusal(h)) return send(Router::problem(400, "Bad Request", *refusal), h.version(), false, false);
    const std::string_view target(h.target().data(), h.target().size());
    const std::size_t limit = state_->router.body_limit_for(target);
    const auto length = parser_->content_length();
    if (length && *length > limit) return on_read(http::error::body_limit, n);
    parser_->body_limit(limit);  // a chunked body is counted as it arrives
    if (limit > state_->router.config().max_body_bytes) {
      // Only an operator's POST may send that much: refused before the body is read.
      if (auto refusal = state_->router.admit_large_body(to_request(h.base())))
        return send(std::move(*refusal), h.version(), false, length.has_value() && *length <= kDrainMaxBytes);
      // A large upload: time allowed at 1 MB/s at least, beyond the header's 30 s.
      stream_.expires_after(kHeaderTimeout + std::chrono::seconds(limit >> 20));
      const auto expect = h[http::field::expect];
      if (beast::iequals(expect, "100-continue") && (!length || *length <= limit)) {
        // The client waits for this before it sends the body (curl does for large ones).
        continue_ = std::make_shared<http::response<http::empty_body>>(http::status::continue_, h.version());
        return http::async_write(stream_, *continue_, [self = shared_from_this()](beast::error_code wec, std::size_t) {
          self->continue_.reset();
          if (wec) return fail(wec, "write 100-continue");
          self->read_body();
        });
      }
    }
    read_body();
  }

  static std::optional<std::string> framing_refusal(const http::request_parser<http::string_body>::value_type& h) {
    int te = 0, cl = 0, host = 0;
    std::string te_value;
    for (const auto& f : h) {
      if (f.name() == http::field::transfer_encoding) {
        ++te;
        te_value = std::string(f.value());
      } else if (f.name() == http::field::content_length) {
        ++cl;
      } else if (f.name() == http::field::host) {
        ++host;
      }
    }
    if (te > 0) {
      std::string v = te_value;
      while (!v.empty() && (v.back() == ' ' || v.back() == '\t')) v.pop_back();
      while (!v.empty() && (v.front() == ' ' || v.front() == '\t')) v.erase(v.begin());
      if (te > 1 || !beast::iequals(v, "chunked"))
        return "Transfer-Encoding '" + te_value.substr(0, 100) +
               "' is not accepted: send the body with Content-Length or 'Transfer-Encoding: chunked' alone (RFC 9112 section 6.1)";
      if (cl > 0) return std::string("a request with both Transfer-Encoding and Content-Length is refused (RFC 9112 section 6.3)");
    }
    if (h.version() >= 11 && host != 1)
      return host == 0 ? std::string("an HTTP/1.1 request needs a Host header (RFC 9112 section 3.2)")
                       : std::string("a request with more than one Host header is refused (RFC 9112 section 3.2)");
    return std::nullopt;
  }

  void read_body() {
    http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::on_read, shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    reading_ = false;
    if (ec == http::error::end_of_stream) return do_close();
    if (ec == http::error::body_limit) {
      // The rest of the body is still coming: answer, then drain it so the client
      // reads the 413 instead of a connection reset.
      return send(state_->router.payload_too_large(to_request(parser_->get().base())), 11, false, true);
    }
    if (ec == http::error::header_limit) {
      return send(Router::problem(431, "Request Header Fields Too Large",
                                  "the request headers are over " + std::to_string(kMaxHeaderBytes / 1024) +
                                      " KiB; send fewer or shorter headers (cookies?)"),
                  11, false, true);
    }
    if (ec == beast::error::timeout || ec == net::error::operation_aborted) return fail(ec, "read");
    if (ec && ec.category() == http::make_error_code(http::error::bad_method).category()) {
      return send(Router::problem(400, "Bad Request", "malformed HTTP request (" + ec.message() + ")"), 11, false,
                  false);
    }
    if (ec) return fail(ec, "read");

    http::request<http::string_body> req = parser_->release();
    const bool keep_alive = req.keep_alive();
    const unsigned version = req.version();
    const bool head = req.method() == http::verb::head;
    const std::string_view target(req.target().data(), req.target().size());
    const std::string_view path = target.substr(0, target.find('?'));

    if (websocket::is_upgrade(req) && path == "/api/v1/ws") {
      auto decision = state_->router.authorize_websocket(to_request(req.base()));
      if (auto* who = std::get_if<Principal>(&decision)) {
        // The WebSocket has its own timeouts.
        stream_.expires_never();
        std::make_shared<WebSocketSession>(stream_.release_socket(), state_, std::move(*who))->run(std::move(req));
        return;
      }
      return send(std::move(std::get<HttpResponse>(decision)), version, false, false);
    }

    HttpRequest r = to_request(req.base());
    r.body = std::move(req.body());
    HttpResponse out = state_->router.handle(r);
    const bool keep = keep_alive && !out.close_connection;
    send(std::move(out), version, keep, false, head);
  }

  void send(HttpResponse out, unsigned version, bool keep_alive, bool drain, bool head = false) {
    auto res = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(out.status), version);
    res->set(http::field::server, server_header());
    for (auto& [name, value] : out.headers) res->insert(name, value);
    res->keep_alive(keep_alive && !state_->stopping);
    if (head) {
      res->content_length(out.body.size());
    } else {
      res->body() = std::move(out.body);
      res->prepare_payload();
    }
    res_ = res;
    stream_.expires_after(kWriteTimeout);
    http::async_write(stream_, *res_,
                      beast::bind_front_handler(&HttpSession::on_write, shared_from_this(), res_->need_eof(), drain));
  }

  void on_write(bool close, bool drain, beast::error_code ec, std::size_t) {
    res_.reset();
    if (ec) return fail(ec, "write");
    if (drain) return do_drain();
    if (close) return do_close();
    do_read();
  }

  void do_drain() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.expires_after(kDrainTimeout);
    buffer_.consume(buffer_.size());
    read_more();
  }

  void read_more() {
    stream_.async_read_some(buffer_.prepare(64 * 1024), [self = shared_from_this()](beast::error_code ec,
                                                                                    std::size_t n) {
      self->drained_ += n;
      if (ec || self->drained_ > kDrainMaxBytes) return;  // done: the socket closes with the session
      self->read_more();
    });
  }

  void do_close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::shared_ptr<SharedState> state_;
  std::shared_ptr<http::response<http::empty_body>> continue_;  // a 100 Continue being written
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<http::response<http::string_body>> res_;
  bool reading_ = false;
  std::size_t drained_ = 0;
};

// ---- listener -----------------------------------------------------------------------------------
class Listener : public std::enable_shared_from_this<Listener> {
 public:
  /// Binds synchronously so start() can report the failure.
  Listener(net::io_context& ioc, const tcp::endpoint& ep, const std::string& where, std::shared_ptr<SharedState> state)
      : ioc_(ioc), acceptor_(net::make_strand(ioc)), retry_(acceptor_.get_executor()), state_(std::move(state)) {
    beast::error_code ec;
    acceptor_.open(ep.protocol(), ec);
    if (!ec) acceptor_.set_option(net::socket_base::reuse_address(true), ec);
    if (!ec) acceptor_.bind(ep, ec);
    if (!ec) acceptor_.listen(net::socket_base::max_listen_connections, ec);
    if (ec) {
      std::string advice = ec == net::error::address_in_use
                               ? "another process is listening there; stop it or choose another port"
                           : ec == net::error::access_denied ? "ports below 1024 need privileges; choose a port ≥ 1024"
                                                             : "check the host and port in the configuration";
      throw std::runtime_error("cannot listen on " + where + ": " + ec.message() + "; " + advice);
    }
  }

  int port() const { return acceptor_.local_endpoint().port(); }

  void run() { net::dispatch(acceptor_.get_executor(), beast::bind_front_handler(&Listener::do_accept, shared_from_this())); }

  void stop() {
    net::post(acceptor_.get_executor(), [self = shared_from_this()] {
      beast::error_code ec;
      self->acceptor_.close(ec);
      self->retry_.cancel();
    });
  }

 private:
  void do_accept() {
    if (!acceptor_.is_open()) return;
    acceptor_.async_accept(net::make_strand(ioc_), beast::bind_front_handler(&Listener::on_accept, shared_from_this()));
  }

  void on_accept(beast::error_code ec, tcp::socket socket) {
    if (ec == net::error::operation_aborted || !acceptor_.is_open()) return;
    if (ec) {
      // E.g. out of file descriptors: wait a little instead of spinning.
      spdlog::warn("http: accept failed: {}; retrying in 100 ms", ec.message());
      retry_.expires_after(100ms);
      retry_.async_wait([self = shared_from_this()](beast::error_code e) {
        if (!e) self->do_accept();
      });
      return;
    }
    if (!state_->stopping) std::make_shared<HttpSession>(std::move(socket), state_)->run();
    do_accept();
  }

  net::io_context& ioc_;
  tcp::acceptor acceptor_;
  net::steady_timer retry_;
  std::shared_ptr<SharedState> state_;
};

}  // namespace

// ---- Server ---------------------------------------------------------------------------------------
struct Server::Impl {
  Impl(ServerConfig c, std::shared_ptr<db::Database> d, jobs::JobService& jobs, EventBus& events, Auth& auth)
      : cfg(std::move(c)),
        db(std::move(d)),
        router(RouterConfig{.web_root = cfg.web_root, .max_upload_bytes = cfg.max_upload_bytes}, jobs, auth),
        state(std::make_shared<SharedState>(router, events)),
        ioc(std::max(1, cfg.threads)) {}

  ServerConfig cfg;
  std::shared_ptr<db::Database> db;  // the services' database: kept open while serving
  Router router;
  std::shared_ptr<SharedState> state;
  net::io_context ioc;  // after router and state: destroyed first, with the sessions it holds
  std::shared_ptr<Listener> listener;
  std::vector<std::thread> threads;
  std::mutex m;
  int port = 0;
  bool started = false;
  bool stopped = false;
};

Server::Server(ServerConfig config, std::shared_ptr<db::Database> db, jobs::JobService& jobs, EventBus& events,
               Auth& auth)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(db), jobs, events, auth)) {}

Server::~Server() { stop(); }

void Server::start() {
  std::lock_guard lk(impl_->m);
  auto& I = *impl_;
  const std::string where = I.cfg.host + ":" + std::to_string(I.cfg.port);
  if (I.started) throw std::runtime_error("the server on " + where + " is already started");
  if (I.cfg.threads < 1) throw std::runtime_error("the server on " + where + " needs threads ≥ 1");
  if (I.cfg.port < 0 || I.cfg.port > 65535)
    throw std::runtime_error("cannot listen on " + where + ": the port must be 0…65535");
  beast::error_code ec;
  tcp::resolver resolver(I.ioc);
  const auto results = resolver.resolve(I.cfg.host, std::to_string(I.cfg.port),
                                        tcp::resolver::passive | tcp::resolver::numeric_service, ec);
  if (ec || results.empty())
    throw std::runtime_error("cannot listen on " + where + ": the host does not resolve (" + ec.message() +
                             "); use an address such as 127.0.0.1 or 0.0.0.0");
  I.listener = std::make_shared<Listener>(I.ioc, results.begin()->endpoint(), where, I.state);
  I.port = I.listener->port();
  I.listener->run();
  I.started = true;
  for (int i = 0; i < I.cfg.threads; ++i) {
    I.threads.emplace_back([&ioc = I.ioc] {
      for (;;) {
        try {
          ioc.run();
          return;
        } catch (const std::exception& e) {
          spdlog::error("http: an io handler threw: {}; the server continues", e.what());
        }
      }
    });
  }
  spdlog::info("http: listening on {}:{}", I.cfg.host, I.port);
}

int Server::port() const {
  std::lock_guard lk(impl_->m);
  return impl_->port;
}

void Server::stop() {
  std::lock_guard lk(impl_->m);
  auto& I = *impl_;
  if (!I.started || I.stopped) return;
  I.stopped = true;
  I.state->stopping = true;
  I.listener->stop();
  I.state->shutdown_all();
  if (const std::size_t left = I.state->wait_empty(kStopDeadline); left > 0)
    spdlog::warn("http: {} connection(s) still open {} s after stop; closing them", left,
                 std::chrono::duration_cast<std::chrono::seconds>(kStopDeadline).count());
  I.ioc.stop();
  for (auto& t : I.threads) t.join();
  I.threads.clear();
  I.listener.reset();
  spdlog::info("http: stopped");
}

}  // namespace navcal::server
