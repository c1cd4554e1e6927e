#include "navcal/drivers/tcp_terminal_link.hpp"

#include <array>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/formats/nmea.hpp"

namespace navcal::drivers {

namespace asio = boost::asio;
using asio::ip::tcp;

namespace {

std::int64_t now_ns(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}
std::int64_t now_ns(std::chrono::system_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

}  // namespace

struct TcpTerminalLink::Impl {
  TcpTerminalLinkConfig cfg;
  std::string name;

  // Owned by the reader thread while it runs; touched by open()/close() only
  // when no reader thread exists, or through asio::post.
  asio::io_context io;
  tcp::socket socket{io};
  formats::LineFramer framer;
  std::uint64_t framer_overlong_seen = 0;
  std::array<char, 64 * 1024> rx{};
  std::thread reader;

  // Shared with next_imu() callers.
  mutable std::mutex mu;
  std::condition_variable cv;
  std::deque<core::ImuSample> queue;
  LinkCounters counters;
  bool opened = false;   ///< open() succeeded at least once
  bool ended = false;    ///< the current connection is over; `end_reason` says why
  std::string end_reason;

  explicit Impl(TcpTerminalLinkConfig c)
      : cfg(std::move(c)), name("terminal " + cfg.host + ":" + std::to_string(cfg.port)), framer(cfg.max_line) {}

  void start_read() {
    socket.async_read_some(asio::buffer(rx), [this](const boost::system::error_code& ec, std::size_t n) { on_read(ec, n); });
  }

  void on_read(const boost::system::error_code& ec, std::size_t n) {
    if (n > 0) handle_bytes(std::string_view(rx.data(), n));
    if (ec) {
      std::string reason;
      if (ec == asio::error::eof) reason = "connection closed by the terminal";
      else if (ec == asio::error::operation_aborted) reason = "link closed by the station";
      else reason = "connection failed (" + ec.message() + ")";
      end(reason);
      boost::system::error_code ignored;
      socket.close(ignored);
      return;
    }
    start_read();
  }

  void end(const std::string& reason) {
    {
      std::lock_guard lk(mu);
      if (!ended) {
        ended = true;
        end_reason = reason;
      }
    }
    cv.notify_all();
  }

  // One stamp per read completion: every line in the chunk arrived together.
  void handle_bytes(std::string_view bytes) {
    const std::int64_t steady = now_ns(std::chrono::steady_clock::now());
    const std::int64_t system = now_ns(std::chrono::system_clock::now());
    std::lock_guard lk(mu);
    counters.bytes += bytes.size();
    bool pushed = false;
    framer.push(bytes, [&](std::string_view line) {
      auto r = formats::parse_gtimu(line);
      if (r.sample) {
        r.sample->host_steady_ns = steady;
        r.sample->host_system_ns = system;
        ++counters.lines_ok;
        if (cfg.queue_capacity == 0) {
          ++counters.dropped_queue_full;
          return;
        }
        if (queue.size() >= cfg.queue_capacity) {
          queue.pop_front();  // keep the newest: a consumer that fell behind wants the present
          ++counters.dropped_queue_full;
        }
        queue.push_back(*r.sample);
        pushed = true;
        return;
      }
      // lines_rejected is the sum of the four rejection counters below; a
      // sample dropped because the queue was full was a good line (lines_ok)
      // and is counted only in dropped_queue_full.
      ++counters.lines_rejected;
      switch (r.error) {
        case formats::ParseError::NoChecksum:
        case formats::ParseError::BadChecksum: ++counters.checksum_errors; break;
        case formats::ParseError::NoStart:  // a '#' line: another protocol (e.g. NovAtel ASCII)
        case formats::ParseError::WrongSentence: ++counters.unknown_sentences; break;
        default: ++counters.malformed; break;
      }
    });
    const std::uint64_t ov = framer.overlong();
    if (ov != framer_overlong_seen) {
      counters.overlong += ov - framer_overlong_seen;
      counters.lines_rejected += ov - framer_overlong_seen;
      framer_overlong_seen = ov;
    }
    if (pushed) cv.notify_all();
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
  {
    std::lock_guard lk(d.mu);
    if (d.opened && !d.ended) return;  // already connected and reading
  }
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

  d.framer = formats::LineFramer(d.cfg.max_line);
  d.framer_overlong_seen = 0;
  {
    std::lock_guard lk(d.mu);
    d.opened = true;
    d.ended = false;
    d.end_reason.clear();
  }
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
  d.end("link closed by the station");
}

std::optional<core::ImuSample> TcpTerminalLink::next_imu(std::chrono::milliseconds timeout) {
  auto& d = *impl_;
  std::unique_lock lk(d.mu);
  if (!d.opened && d.queue.empty()) throw DeviceError(d.name, "link is not open (call open() first)");
  d.cv.wait_for(lk, timeout, [&] { return !d.queue.empty() || d.ended; });
  if (!d.queue.empty()) {
    core::ImuSample s = d.queue.front();
    d.queue.pop_front();
    return s;
  }
  if (d.ended) throw DeviceError(d.name, d.end_reason);
  return std::nullopt;
}

void TcpTerminalLink::discard_pending() {
  std::lock_guard lk(impl_->mu);
  impl_->queue.clear();
}

LinkCounters TcpTerminalLink::counters() const {
  std::lock_guard lk(impl_->mu);
  return impl_->counters;
}

}  // namespace navcal::drivers
