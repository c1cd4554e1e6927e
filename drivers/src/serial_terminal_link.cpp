#include "navcal/drivers/serial_terminal_link.hpp"

#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/serial_port.hpp>
#include <thread>

#include "navcal/drivers/device_error.hpp"
#include "terminal_stream.hpp"

namespace navcal::drivers {

namespace asio = boost::asio;

namespace {

constexpr std::array<int, 7> kBaudRates = {9600, 19200, 38400, 57600, 115200, 230400, 460800};

std::string baud_rate_list() {
  std::string s;
  for (int b : kBaudRates) {
    if (!s.empty()) s += ", ";
    s += std::to_string(b);
  }
  return s;
}

}  // namespace

bool is_supported_baud_rate(int baud_rate) {
  for (int b : kBaudRates)
    if (b == baud_rate) return true;
  return false;
}

struct SerialTerminalLink::Impl {
  SerialTerminalLinkConfig cfg;
  std::string name;

  // Owned by the reader thread while it runs; touched by open()/close() only
  // when no reader thread exists, or through asio::post.
  asio::io_context io;
  asio::serial_port port{io};
  std::array<char, 16 * 1024> rx{};
  std::thread reader;

  // Framing, parsing, the queue and the counters, shared with next_imu() callers.
  detail::TerminalStream stream;

  explicit Impl(SerialTerminalLinkConfig c)
      : cfg(std::move(c)), name("terminal " + cfg.device), stream(name, cfg.max_line, cfg.queue_capacity, cfg.gpfpd_status) {}

  void start_read() {
    port.async_read_some(asio::buffer(rx), [this](const boost::system::error_code& ec, std::size_t n) { on_read(ec, n); });
  }

  void on_read(const boost::system::error_code& ec, std::size_t n) {
    if (n > 0) stream.push_bytes(std::string_view(rx.data(), n));
    if (ec) {
      std::string reason;
      if (ec == asio::error::eof) reason = "port closed (end of file: the terminal hung up or was unplugged)";
      else if (ec == asio::error::operation_aborted) reason = "link closed by the station";
      else reason = "port lost (" + ec.message() + "; the adapter was unplugged or the terminal hung up?)";
      stream.end(reason);
      boost::system::error_code ignored;
      port.close(ignored);
      return;
    }
    start_read();
  }

  // Throws with `what` and the system's reason, leaving the port closed.
  [[noreturn]] void fail(const std::string& what, const boost::system::error_code& ec) {
    boost::system::error_code ignored;
    port.close(ignored);
    throw DeviceError(name, what + " (" + ec.message() + ")");
  }

  void join_reader() {
    if (reader.joinable()) reader.join();
  }
};

SerialTerminalLink::SerialTerminalLink(SerialTerminalLinkConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}

SerialTerminalLink::~SerialTerminalLink() { close(); }

std::string SerialTerminalLink::name() const { return impl_->name; }

void SerialTerminalLink::open() {
  auto& d = *impl_;
  if (d.stream.live()) return;  // already open and reading
  d.join_reader();  // a previous opening's reader has finished or is finishing
  if (d.cfg.device.empty()) throw DeviceError(d.name, "cannot open (no device path given)");
  if (!is_supported_baud_rate(d.cfg.baud_rate))
    throw DeviceError(d.name, "cannot open (baud rate " + std::to_string(d.cfg.baud_rate) +
                                  " bit/s is not supported; use one of " + baud_rate_list() + ")");

  d.io.restart();
  d.port = asio::serial_port(d.io);
  boost::system::error_code ec;
  d.port.open(d.cfg.device, ec);
  if (ec) d.fail("cannot open the port", ec);
  using base = asio::serial_port_base;
  d.port.set_option(base::baud_rate(static_cast<unsigned>(d.cfg.baud_rate)), ec);
  if (ec) d.fail("cannot set " + std::to_string(d.cfg.baud_rate) + " bit/s", ec);
  d.port.set_option(base::character_size(8), ec);
  if (!ec) d.port.set_option(base::parity(base::parity::none), ec);
  if (!ec) d.port.set_option(base::stop_bits(base::stop_bits::one), ec);
  if (ec) d.fail("cannot set 8N1 framing", ec);
  d.port.set_option(base::flow_control(base::flow_control::none), ec);
  if (ec) d.fail("cannot turn flow control off", ec);

  d.stream.begin();
  d.start_read();
  d.reader = std::thread([&d] { d.io.run(); });
}

void SerialTerminalLink::close() noexcept {
  auto& d = *impl_;
  if (d.reader.joinable()) {
    // The port belongs to the reader thread: close it there. The pending read
    // completes with operation_aborted and run() returns.
    asio::post(d.io, [&d] {
      boost::system::error_code ignored;
      d.port.cancel(ignored);
      d.port.close(ignored);
    });
    d.reader.join();
    // If the reader had already stopped on its own, the close above is still
    // queued: run it now so it cannot hit the port of a later open().
    d.io.restart();
    d.io.poll();
  }
  d.stream.end("link closed by the station");
}

std::optional<core::ImuSample> SerialTerminalLink::next_imu(std::chrono::milliseconds timeout) {
  return impl_->stream.next(timeout);
}

std::optional<core::NavEpoch> SerialTerminalLink::next_nav(std::chrono::milliseconds timeout) {
  return impl_->stream.next_nav(timeout);
}

void SerialTerminalLink::discard_pending() { impl_->stream.discard(); }

LinkCounters SerialTerminalLink::counters() const { return impl_->stream.counters(); }

}  // namespace navcal::drivers
