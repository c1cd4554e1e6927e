#pragma once
// CALTT-3 turntable over Modbus TCP through libmodbus (client side).
//
// A poll thread at `poll_hz` (20–50 Hz) writes HEARTBEAT_IN and reads the
// status registers with a short timeout; after three consecutive failures the
// driver enters LinkLost, stops accepting commands, and never resumes on its own.
// reconnect() reads the state and sends STOP before anything else.
#include <memory>
#include <string>

#include "navcal/drivers/caltt3.hpp"
#include "navcal/drivers/turntable.hpp"

namespace navcal::drivers {

struct ModbusTurntableConfig {
  std::string host = "127.0.0.1";
  int port = 502;
  int unit_id = 1;
  double poll_hz = 25.0;
  int response_timeout_ms = 100;
  int failures_to_link_lost = 3;
  caltt3::WordOrder word_order = caltt3::WordOrder::ABCD;
};

class ModbusTurntable final : public Turntable {
 public:
  explicit ModbusTurntable(ModbusTurntableConfig cfg);
  ~ModbusTurntable() override;

  std::string name() const override;
  void connect() override;
  /// After LinkLost: connect again, read state, STOP, and resume polling.
  void reconnect();
  LinkState link_state() const override;
  TurntableStatus status() const override;
  void prepare(TableAxis axis) override;
  void run_rate(TableAxis axis, double rate_radps, double accel_radps2) override;
  void move_to(TableAxis axis, double position_rad, double rate_radps, double accel_radps2) override;
  void stop_all() noexcept override;
  double rate_limit_radps(TableAxis axis) const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers
