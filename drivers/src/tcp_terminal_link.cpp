#include "navcal/drivers/tcp_terminal_link.hpp"

#include <array>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <chrono>
#include <thread>

#include "navcal/drivers/device_error.hpp"
#include "terminal_stream.hpp"

namespace navcal::drivers {

namespace asio = boost::asio;
using asio::ip::tcp;

struct TcpTerminalLink::Impl {
  TcpTerminalLinkConfig cfg;
  std::string name;

  // Owned by the reader thread while it runs; touched by open()/close() only
  // when no reader thread exists, or through asio::post.
  asio::io_context io;
  tcp::socket socket{io};
  std::array<char, 64 * 1024> rx{};
  std::thread reader;

  // Framing, parsing, the queue and the counters, shared with next_imu() callers.
  detail::TerminalStream stream;

  explicit Impl(TcpTerminalLinkConfig c)
      : cfg(std::move(c)),
        name("terminal " + cfg.host + ":" + std::to_string(cfg.port)),
        stream(name, cfg.max_line, cfg.queue_capacity, cfg.gpfpd_status) {}

  void start_read() {
    socket.async_read_some(asio::buffer(rx), [this](const boost::system::error_code& ec, std::size_t n) { on_read(ec, n); });
  }

  void on_read(const boost::system::error_code& ec, std::size_t n) {
    if (n > 0) stream.push_bytes(std::string_view(rx.data(), n));
    if (ec) {
      std::string reason;
      if (ec == asio::error::eof) reason = "connection closed by the terminal";
      else if (ec == asio::error::operation_aborted) reason = "link closed by the station";
      else reason = "connection failed (" + ec.message() + ")";
      stream.end(reason);
      boost::system::error_code ignored;
      socket.close(ignored);
      return;
    }
    start_read();
  }

  void join_reader() {
    if (reader.joinable()) reader.join();
  }
};

TcpTerminalLink::TcpTerminalLink(TcpTerminalLinkConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}

TcpTerminalLink::~TcpTerminalLink() { close(); }

std::string TcpTerminalLink::name() const { return impl_->name; }

void TcpTerminalLink::open() {
  auto& d = *impl_;
  if (d.stream.live()) return;  // already connected and reading
  d.join_reader();  // a previous connection's reader has finished or is finishing
  if (d.cfg.port <= 0 || d.cfg.port > 65535) throw DeviceError(d.name, "cannot connect (port must be within 1…65535)");
  if (d.cfg.connect_timeout_ms <= 0) throw DeviceError(d.name, "cannot connect (connect timeout must be > 0 ms)");

  d.io.restart();
  d.socket = tcp::socket(d.io);
  boost::system::error_code result = asio::error::would_block;
  tcp::resolver resolver(d.io);
  resolver.async_resolve(d.cfg.host, std::to_string(d.cfg.port),
                         [&](const boost::system::error_code& ec, tcp::resolver::results_type eps) {
                           if (ec) {
                             result = ec;
                             return;
                           }
                           asio::async_connect(d.socket, eps, [&](const boost::system::error_code& ec2, const tcp::endpoint&) {
                             result = ec2;
                           });
                         });
  d.io.run_for(std::chrono::milliseconds(d.cfg.connect_timeout_ms));
  if (result == asio::error::would_block) {
    // Deadline passed: cancel, then let the aborted handlers run before the
    // stack variables they capture go away.
    resolver.cancel();
    boost::system::error_code ignored;
    d.socket.close(ignored);
    d.io.restart();
    d.io.run();
    throw DeviceError(d.name, "cannot connect (no answer within " + std::to_string(d.cfg.connect_timeout_ms) + " ms)");
  }
  if (result) {
    boost::system::error_code ignored;
    d.socket.close(ignored);
    throw DeviceError(d.name, "cannot connect (" + result.message() + ")");
  }
  boost::system::error_code ignored;
  d.socket.set_option(tcp::no_delay(true), ignored);

  d.stream.begin();
  d.io.restart();
  d.start_read();
  d.reader = std::thread([&d] { d.io.run(); });
}

void TcpTerminalLink::close() noexcept {
  auto& d = *impl_;
  if (d.reader.joinable()) {
    // The socket belongs to the reader thread: close it there. The pending
    // read completes with operation_aborted and run() returns.
    asio::post(d.io, [&d] {
      boost::system::error_code ignored;
      d.socket.shutdown(tcp::socket::shutdown_both, ignored);
      d.socket.close(ignored);
    });
    d.reader.join();
    // If the reader had already stopped on its own, the close above is still
    // queued: run it now so it cannot hit the socket of a later open().
    d.io.restart();
    d.io.poll();
  }
  d.stream.end("link closed by the station");
}

std::optional<core::ImuSample> TcpTerminalLink::next_imu(std::chrono::milliseconds timeout) {
  return impl_->stream.next(timeout);
}

std::optional<core::NavEpoch> TcpTerminalLink::next_nav(std::chrono::milliseconds timeout) {
  return impl_->stream.next_nav(timeout);
}

void TcpTerminalLink::discard_pending() { impl_->stream.discard(); }

LinkCounters TcpTerminalLink::counters() const { return impl_->stream.counters(); }

}  // namespace navcal::drivers
