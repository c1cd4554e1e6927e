#pragma once
// The lab's environment sensor: air temperature and relative humidity where
// the terminal is calibrated (SPEC §6.1: (20 ± 3) °C, 30 %–85 % RH). Readings
// go on the job's `environment` stream; the job holds while they are outside.
#include <string>

namespace navcal::drivers {

/// One reading, edge units in the names (°C and % RH are the lab's units and
/// the specification's; nothing in core computes with them).
struct EnvironmentReading {
  double temperature_c = 0;
  double humidity_pct = 0;
};

class EnvironmentSensor {
 public:
  virtual ~EnvironmentSensor() = default;
  /// One reading now. Throws DeviceError naming the sensor and the fault.
  virtual EnvironmentReading read() = 0;
  /// "environment 127.0.0.1:1503".
  virtual std::string name() const = 0;
};

}  // namespace navcal::drivers
