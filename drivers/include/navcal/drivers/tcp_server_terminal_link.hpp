#pragma once
// Terminal output over TCP with navcal as the server: the terminal (or a
// serial-to-Ethernet converter in TCP client mode) connects to navcal. Boost.Asio
// kept out of this header; framed with LineFramer and parsed as $GTIMU,
// $GPFPD and #INSPVAXA, as TcpTerminalLink does.
#include <memory>
#include <string>

#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/terminal_link.hpp"

namespace navcal::drivers {

struct TcpServerTerminalLinkConfig {
  std::string host = "127.0.0.1";  ///< address to listen on ("0.0.0.0": every interface)
  int port = 0;                    ///< 0: any free port (see port())
  std::size_t max_line = 512;
  std::size_t queue_capacity = 1'000'000;  ///< samples held before the oldest are dropped (counted)
  /// Reads the $GPFPD status byte into NavEpoch::solution (see GpfpdStatusMap).
  formats::GpfpdStatusMap gpfpd_status = formats::GpfpdStatusMap::defaults();
};

/// One terminal connection at a time. A newer connection REPLACES the current
/// one (which is closed): a terminal that power-cycles or re-dials leaves a
/// half-open connection behind that would otherwise block it; samples already
/// queued from the old connection are kept, and the stream does not end.
///
/// open() binds and listens, and returns without waiting for the terminal;
/// next_imu returns nullopt until one connects and sends. When the connected
/// terminal hangs up, the stream ends (next_imu throws after the queue drains)
/// and nothing more is accepted until open() is called again; the listening
/// port stays bound until close(), so a terminal reconnecting meanwhile waits
/// in the listen backlog and is accepted by that open().
///
/// name() is "terminal server <host>:<port>", with the bound port once open.
class TcpServerTerminalLink final : public TerminalLink {
 public:
  explicit TcpServerTerminalLink(TcpServerTerminalLinkConfig cfg);
  ~TcpServerTerminalLink() override;
  std::string name() const override;
  /// DeviceError when the address cannot be resolved or the port cannot be bound.
  void open() override;
  void close() noexcept override;
  std::optional<core::ImuSample> next_imu(std::chrono::milliseconds timeout) override;
  std::optional<core::NavEpoch> next_nav(std::chrono::milliseconds timeout) override;
  void discard_pending() override;
  LinkCounters counters() const override;

  /// The bound port while listening (the configured one, or the system's
  /// choice for port 0); 0 when not listening.
  int port() const;
  /// Terminal connections accepted since construction.
  std::uint64_t connections_accepted() const;
  /// A terminal is connected right now.
  bool connected() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers
