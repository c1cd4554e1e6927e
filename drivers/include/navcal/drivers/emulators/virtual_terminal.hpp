#pragma once
// Virtual terminal, first form: senses the table plate's motion, the earth rate
// and gravity at the lab through a seeded error model and streams $GTIMU
// sentences (NMEA XOR checksum, "\r\n") at a fixed rate to every TCP client.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>

#include "navcal/core/imu_error_model.hpp"
#include "navcal/core/orientation.hpp"
#include "navcal/drivers/emulators/plate_motion.hpp"

namespace navcal::drivers::emulators {

struct VirtualTerminalConfig {
  std::string host = "127.0.0.1";
  int port = 0;                       ///< 0 = pick a free port
  double output_rate_hz = 100.0;
  double latitude_rad = 0.0;          ///< the lab's latitude (earth rate, gravity)
  double height_m = 0.0;
  std::uint64_t seed = 1;
  core::GyroErrorModel gyro;
  Eigen::Vector3d accel_bias_mps2 = Eigen::Vector3d::Zero();
  double temperature_c = 41.0;
};

/// Reads {"seed", "gyro": {"scale_factor_ppm": [..3], "bias_dph": [..3],
/// "misalignment_arcsec": {"yx","zx","xy","zy","xz","yz"}, "arw_dpsh"}} into a config
/// (other fields keep their defaults). Throws std::invalid_argument naming the field.
VirtualTerminalConfig virtual_terminal_config_from_json(const std::string& json_text, VirtualTerminalConfig base = {});

class VirtualTerminal {
 public:
  explicit VirtualTerminal(VirtualTerminalConfig cfg);
  ~VirtualTerminal();
  VirtualTerminal(const VirtualTerminal&) = delete;
  VirtualTerminal& operator=(const VirtualTerminal&) = delete;

  void start();          ///< listen and accept clients (throws std::runtime_error)
  void stop() noexcept;
  int port() const;
  std::string endpoint() const;

  /// The physics thread's hook: feed every plate motion step, in order.
  void on_plate_motion(const PlateMotion& m);
  /// How the terminal is mounted on the plate (the virtual fixture calls this).
  void set_mounting(core::AxisUp o);
  core::AxisUp mounting() const;

  const VirtualTerminalConfig& config() const;
  std::uint64_t sentences_sent() const;

  /// Faults: stop talking (until cleared) / emit garbage lines between sentences.
  void set_silent(bool silent);
  void set_garbage(bool garbage);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers::emulators
