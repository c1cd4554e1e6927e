#include "navcal/drivers/tcp_server_terminal_link.hpp"

#include <array>
#include <atomic>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <optional>
#include <thread>

#include "navcal/drivers/device_error.hpp"
#include "terminal_stream.hpp"

namespace navcal::drivers {

namespace asio = boost::asio;
using asio::ip::tcp;

namespace {

std::string server_name(const std::string& host, int port) {
  return "terminal server " + host + ":" + std::to_string(port);
}

// One accepted terminal connection; shared with its pending read.
struct Connection {
  explicit Connection(tcp::socket s) : socket(std::move(s)) {
    boost::system::error_code ec;
    const auto ep = socket.remote_endpoint(ec);
    peer = ec ? std::string("unknown peer") : ep.address().to_string() + ":" + std::to_string(ep.port());
  }
  tcp::socket socket;
  std::string peer;
  std::array<char, 64 * 1024> rx{};
};

}  // namespace

struct TcpServerTerminalLink::Impl {
  TcpServerTerminalLinkConfig cfg;

  // The I/O thread's while it runs; open()/close() reach them through
  // asio::post, or directly only when no I/O thread exists.
  asio::io_context io;
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work;
  tcp::acceptor acceptor{io};
  asio::steady_timer retry{io};
  std::shared_ptr<Connection> current;  ///< the connection being read
  std::optional<tcp::socket> held;      ///< accepted after the stream ended: adopted by the next open()
  bool want_accept = false;             ///< the stream is live: keep accepting
  bool accepting = false;               ///< an async_accept is pending
  std::thread runner;

  // Caller side (open()/close()).
  bool listening = false;

  std::atomic<int> bound_port{0};
  std::atomic<std::uint64_t> accepted{0};
  std::atomic<bool> is_connected{false};

  // Framing, parsing, the queue and the counters, shared with next_imu() callers.
  detail::TerminalStream stream;

  explicit Impl(TcpServerTerminalLinkConfig c)
      : cfg(std::move(c)), stream(server_name(cfg.host, cfg.port), cfg.max_line, cfg.queue_capacity, cfg.gpfpd_status) {}

  void start_accept() {
    if (accepting || !want_accept || !acceptor.is_open()) return;
    accepting = true;
    acceptor.async_accept([this](const boost::system::error_code& ec, tcp::socket s) { on_accept(ec, std::move(s)); });
  }

  void on_accept(const boost::system::error_code& ec, tcp::socket s) {
    accepting = false;
    if (ec == asio::error::operation_aborted) {
      start_accept();  // cancelled by a hang-up, then re-armed by open() before this ran
      return;
    }
    if (ec) {
      // E.g. out of file descriptors, or a peer that reset before the accept
      // completed: the current connection is unaffected; try again shortly.
      retry.expires_after(std::chrono::milliseconds(100));
      retry.async_wait([this](const boost::system::error_code& e) {
        if (!e) start_accept();
      });
      return;
    }
    if (!want_accept) {
      held = std::move(s);  // completed just as the stream ended: the next open() takes it
      return;
    }
    adopt(std::move(s));
    start_accept();
  }

  // A newer connection replaces the current one.
  void adopt(tcp::socket s) {
    if (current) {
      boost::system::error_code ignored;
      current->socket.shutdown(tcp::socket::shutdown_both, ignored);
      current->socket.close(ignored);  // its pending read completes, aborted, and is ignored
    }
    boost::system::error_code ignored;
    s.set_option(tcp::no_delay(true), ignored);
    current = std::make_shared<Connection>(std::move(s));
    ++accepted;
    is_connected = true;
    stream.reset_framer();  // a line cut off by the old connection must not join the new one's
    start_read(current);
  }

  void start_read(const std::shared_ptr<Connection>& c) {
    c->socket.async_read_some(asio::buffer(c->rx),
                              [this, c](const boost::system::error_code& ec, std::size_t n) { on_read(c, ec, n); });
  }

  void on_read(const std::shared_ptr<Connection>& c, const boost::system::error_code& ec, std::size_t n) {
    if (c != current) return;  // replaced by a newer connection, or the link was closed
    if (n > 0) stream.push_bytes(std::string_view(c->rx.data(), n));
    if (ec) {
      std::string reason;
      if (ec == asio::error::eof) reason = "connection closed by the terminal (" + c->peer + ")";
      else if (ec == asio::error::operation_aborted) reason = "link closed by the station";
      else reason = "connection from " + c->peer + " failed (" + ec.message() + ")";
      hang_up();
      stream.end(reason);
      return;
    }
    start_read(c);
  }

  // The stream is over: drop the connection and accept nothing until open().
  void hang_up() {
    want_accept = false;
    boost::system::error_code ignored;
    if (current) {
      current->socket.close(ignored);
      current.reset();
    }
    is_connected = false;
    acceptor.cancel(ignored);
    retry.cancel();
  }

  // Re-armed by open() after a hang-up.
  void resume() {
    want_accept = true;
    if (held) {
      tcp::socket s = std::move(*held);
      held.reset();
      adopt(std::move(s));
    }
    start_accept();
  }
};

TcpServerTerminalLink::TcpServerTerminalLink(TcpServerTerminalLinkConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}

TcpServerTerminalLink::~TcpServerTerminalLink() { close(); }

std::string TcpServerTerminalLink::name() const { return impl_->stream.name(); }

void TcpServerTerminalLink::open() {
  auto& d = *impl_;
  if (d.stream.live()) return;  // listening, and connected or waiting for the terminal
  if (d.listening) {
    // The terminal hung up: listen on the same port for its next connection.
    d.stream.begin();
    asio::post(d.io, [&d] { d.resume(); });
    return;
  }
  const std::string name = server_name(d.cfg.host, d.cfg.port);
  if (d.cfg.port < 0 || d.cfg.port > 65535) throw DeviceError(name, "cannot listen (port must be within 0…65535; 0 = any)");

  d.io.restart();
  boost::system::error_code ec;
  tcp::resolver resolver(d.io);
  const auto results = resolver.resolve(d.cfg.host, std::to_string(d.cfg.port), tcp::resolver::passive, ec);
  if (ec || results.empty())
    throw DeviceError(name, "cannot listen (cannot resolve '" + d.cfg.host + "': " + (ec ? ec.message() : "no address") + ")");
  const tcp::endpoint ep = results.begin()->endpoint();

  d.acceptor = tcp::acceptor(d.io);
  auto fail = [&](const std::string& what) {
    boost::system::error_code ignored;
    d.acceptor.close(ignored);
    throw DeviceError(name, "cannot listen (" + what + ": " + ec.message() + ")");
  };
  d.acceptor.open(ep.protocol(), ec);
  if (ec) fail("socket");
  d.acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
  if (ec) fail("SO_REUSEADDR");
  d.acceptor.bind(ep, ec);
  if (ec) fail("bind");
  d.acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) fail("listen");
  const auto local = d.acceptor.local_endpoint(ec);
  if (ec) fail("local address");

  d.bound_port = local.port();
  d.stream.set_name(server_name(d.cfg.host, local.port()));
  d.listening = true;
  d.stream.begin();
  d.current.reset();
  d.held.reset();
  d.accepting = false;
  d.want_accept = true;
  d.work.emplace(d.io.get_executor());
  d.start_accept();
  d.runner = std::thread([&d] { d.io.run(); });
}

void TcpServerTerminalLink::close() noexcept {
  auto& d = *impl_;
  if (d.runner.joinable()) {
    // Acceptor and connection belong to the I/O thread: close them there;
    // the pending handlers complete, aborted, and run() returns.
    asio::post(d.io, [&d] {
      d.hang_up();
      d.held.reset();
      boost::system::error_code ignored;
      d.acceptor.close(ignored);
    });
    d.work.reset();
    d.runner.join();
    d.io.restart();
    d.io.poll();
  }
  d.listening = false;
  d.bound_port = 0;
  d.stream.end("link closed by the station");
}

std::optional<core::ImuSample> TcpServerTerminalLink::next_imu(std::chrono::milliseconds timeout) {
  return impl_->stream.next(timeout);
}

std::optional<core::NavEpoch> TcpServerTerminalLink::next_nav(std::chrono::milliseconds timeout) {
  return impl_->stream.next_nav(timeout);
}

void TcpServerTerminalLink::discard_pending() { impl_->stream.discard(); }

LinkCounters TcpServerTerminalLink::counters() const { return impl_->stream.counters(); }

int TcpServerTerminalLink::port() const { return impl_->bound_port; }

std::uint64_t TcpServerTerminalLink::connections_accepted() const { return impl_->accepted; }

bool TcpServerTerminalLink::connected() const { return impl_->is_connected; }

}  // namespace navcal::drivers
