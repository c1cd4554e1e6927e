#pragma once
// NavSimulator over GSIM/1 (DESIGN.md "Simulator"; the protocol is described in
// emulators/gsim_emulator.hpp): a TCP client, one JSON object per line. A reader
// thread dispatches replies by request id and queues events (bounded queues;
// what does not fit is counted, never silently lost). Every request has a
// timeout; a refusal or a timeout is a DeviceError naming the simulator
// ("simulator 127.0.0.1:4711: no reply to RUN within 2 s"). After the
// connection is lost every call throws; next_truth/next_gnss/next_event first
// drain what arrived. connect() subscribes to truth, the receiver's fixes and
// PPS, so the truth and GNSS records come through the protocol.
#include <chrono>
#include <cstddef>
#include <memory>
#include <string>

#include "navcal/drivers/nav_simulator.hpp"

namespace navcal::drivers {

struct GsimSimulatorConfig {
  std::string host = "127.0.0.1";
  int port = 4711;
  std::chrono::milliseconds connect_timeout{2000};
  std::chrono::milliseconds request_timeout{2000};
  std::size_t truth_queue_capacity = 2'000'000;  ///< epochs (≈ 2.8 h at 200 Hz) before new ones are dropped (counted)
  std::size_t gnss_queue_capacity = 200'000;  ///< fixes (≈ 5.5 h at 10 Hz)
  std::size_t event_queue_capacity = 100'000;
  bool subscribe_truth = true;
  bool subscribe_pps = true;
  bool subscribe_gnss = true;
};

class GsimSimulator final : public NavSimulator {
 public:
  explicit GsimSimulator(GsimSimulatorConfig cfg);
  ~GsimSimulator() override;
  GsimSimulator(const GsimSimulator&) = delete;
  GsimSimulator& operator=(const GsimSimulator&) = delete;

  std::string name() const override;
  void connect() override;
  void close() noexcept override;
  std::string identify() override;
  SimStatus status() override;
  void load(const std::string& scenario_json_text, std::optional<core::GpsTimeNs> start = std::nullopt) override;
  void configure_imu(const SimImuConfig& c) override;
  void configure_gnss(const SimGnssConfig& c) override;
  void arm() override;
  void run() override;
  void stop() noexcept override;
  void set_signal(const std::string& target, bool on, std::optional<core::GpsTimeNs> at = std::nullopt) override;
  void set_power(double offset_db) override;
  core::GpsTimeNs time() override;
  std::optional<core::NavEpoch> next_truth(std::chrono::milliseconds timeout) override;
  std::optional<core::NavEpoch> next_gnss(std::chrono::milliseconds timeout) override;
  std::optional<SimEvent> next_event(std::chrono::milliseconds timeout) override;
  SimCounters counters() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers
