#pragma once
// A temperature and humidity transmitter on Modbus TCP (libmodbus), as labs
// mount beside a rate table: two 16-bit registers, temperature as a signed
// value and humidity as an unsigned one, each in units of `scale` (0.1 °C and
// 0.1 % RH on most transmitters). The register addresses, their kind (input
// or holding) and the scales are configuration, so one driver reads the
// common transmitters.
#include <memory>
#include <string>

#include "navcal/drivers/environment_sensor.hpp"

namespace navcal::drivers {

struct ModbusEnvironmentSensorConfig {
  std::string host = "127.0.0.1";
  int port = 502;
  int unit_id = 1;
  bool input_registers = true;  ///< function 04 (input); false: 03 (holding)
  int temperature_register = 0;
  int humidity_register = 1;
  double temperature_scale_c = 0.1;   ///< °C per count (signed 16-bit)
  double humidity_scale_pct = 0.1;    ///< % RH per count (unsigned 16-bit)
  int response_timeout_ms = 1000;
};

class ModbusEnvironmentSensor final : public EnvironmentSensor {
 public:
  /// Connects; throws DeviceError when the transmitter cannot be reached.
  explicit ModbusEnvironmentSensor(ModbusEnvironmentSensorConfig cfg);
  ~ModbusEnvironmentSensor() override;
  ModbusEnvironmentSensor(const ModbusEnvironmentSensor&) = delete;
  ModbusEnvironmentSensor& operator=(const ModbusEnvironmentSensor&) = delete;

  /// Throws DeviceError for a failed transaction (timeout, exception reply, a
  /// lost link: it reconnects on the next read) or a reading no transmitter
  /// gives (outside −40…85 °C or 0…100 % RH).
  EnvironmentReading read() override;
  std::string name() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers
