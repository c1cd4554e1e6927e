#pragma once
// A virtual temperature and humidity transmitter: a libmodbus TCP server with
// the layout ModbusEnvironmentSensor reads by default (registers 0 and 1, both
// as input and as holding registers: temperature in 0.1 °C signed, humidity
// in 0.1 % RH). The virtual station's lab air; tests move it out of the
// specification's range to make a job hold.
#include <memory>
#include <string>

namespace navcal::drivers::emulators {

struct EnvironmentEmulatorConfig {
  std::string host = "127.0.0.1";
  int port = 0;  ///< 0: an ephemeral port
  double temperature_c = 20.6;
  double humidity_pct = 46.0;
};

class EnvironmentEmulator {
 public:
  explicit EnvironmentEmulator(EnvironmentEmulatorConfig cfg);
  ~EnvironmentEmulator();
  EnvironmentEmulator(const EnvironmentEmulator&) = delete;
  EnvironmentEmulator& operator=(const EnvironmentEmulator&) = delete;

  void start();  ///< binds and serves; throws std::runtime_error
  void stop() noexcept;
  int port() const;
  std::string endpoint() const;
  /// The air from now on (rounded to the registers' 0.1 steps).
  void set(double temperature_c, double humidity_pct);
  /// While set, requests are read and never answered (the client times out).
  void stall(bool on);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers::emulators
