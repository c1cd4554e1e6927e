#pragma once
// Terminal output over a TCP client connection (Boost.Asio kept out of this
// header), framed with LineFramer and parsed as $GTIMU (next_imu) and as
// $GPFPD / #INSPVAXA navigation solutions (next_nav).
#include <memory>
#include <string>

#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/terminal_link.hpp"

namespace navcal::drivers {

struct TcpTerminalLinkConfig {
  std::string host = "127.0.0.1";
  int port = 0;
  int connect_timeout_ms = 2000;
  std::size_t max_line = 512;
  std::size_t queue_capacity = 1'000'000;  ///< samples held before the oldest are dropped (counted)
  /// Reads the $GPFPD status byte into NavEpoch::solution (see GpfpdStatusMap).
  formats::GpfpdStatusMap gpfpd_status = formats::GpfpdStatusMap::defaults();
};

class TcpTerminalLink final : public TerminalLink {
 public:
  explicit TcpTerminalLink(TcpTerminalLinkConfig cfg);
  ~TcpTerminalLink() override;
  std::string name() const override;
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
