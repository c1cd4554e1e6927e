#pragma once
// Terminal output over a serial port (RS-232/RS-422 adapter, USB-serial):
// 8 data bits, no parity, 1 stop bit, no flow control, read with Boost.Asio
// (kept out of this header), framed with LineFramer and parsed as $GTIMU,
// $GPFPD and #INSPVAXA — exactly as TcpTerminalLink does.
#include <memory>
#include <string>

#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/terminal_link.hpp"

namespace navcal::drivers {

struct SerialTerminalLinkConfig {
  std::string device;       ///< port path, e.g. "/dev/ttyUSB0"
  int baud_rate = 115200;   ///< [bit/s]: 9600, 19200, 38400, 57600, 115200, 230400 or 460800
  std::size_t max_line = 512;
  std::size_t queue_capacity = 1'000'000;  ///< samples held before the oldest are dropped (counted)
  /// Reads the $GPFPD status byte into NavEpoch::solution (see GpfpdStatusMap).
  formats::GpfpdStatusMap gpfpd_status = formats::GpfpdStatusMap::defaults();
};

/// True for the baud rates the link accepts (see SerialTerminalLinkConfig).
bool is_supported_baud_rate(int baud_rate);

/// name() is "terminal <device>". The stream ends (next_imu throws after the
/// queue drains) when the port reports end of file or a read error — a
/// USB-serial adapter unplugged, a pseudo-terminal's other side closed — or
/// on close(). open() again reopens the port.
class SerialTerminalLink final : public TerminalLink {
 public:
  explicit SerialTerminalLink(SerialTerminalLinkConfig cfg);
  ~SerialTerminalLink() override;
  std::string name() const override;
  /// Opens and configures the port. DeviceError for an unsupported baud rate,
  /// a port that does not exist or cannot be opened, or settings it refuses.
  void open() override;
  void close() noexcept override;
  std::optional<core::ImuSample> next_imu(std::chrono::milliseconds timeout) override;
  std::optional<core::NavEpoch> next_nav(std::chrono::milliseconds timeout) override;
  void discard_pending() override;
  LinkCounters counters() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers
