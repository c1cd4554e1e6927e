#pragma once
// A station: the devices of one calibration bench, as the runner sees them.
// Procedures receive drivers through their interfaces; the station's factories
// construct them (real hardware links, or links to the virtual station's
// loopback devices — the procedures cannot tell the difference).
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "navcal/core/record_compare.hpp"
#include "navcal/core/scale_factor.hpp"
#include "navcal/drivers/environment_sensor.hpp"
#include "navcal/drivers/fixture.hpp"
#include "navcal/drivers/nav_simulator.hpp"
#include "navcal/drivers/terminal_control.hpp"
#include "navcal/drivers/terminal_link.hpp"
#include "navcal/drivers/turntable.hpp"

namespace navcal::server::jobs {

struct DeviceInfo {
  std::string kind;      ///< "turntable", "terminal", "simulator"
  std::string protocol;  ///< "caltt-3", "gtimu-tcp", "gsim-1"
  std::string endpoint;  ///< "127.0.0.1:40123"
};

/// The environment a calibration runs in (SPEC §6.1): (20 ± 3) °C, 30 %–85 % RH.
struct EnvironmentLimits {
  double temperature_min_c = 17, temperature_max_c = 23;
  double humidity_min_pct = 30, humidity_max_pct = 85;
  bool admits(const drivers::EnvironmentReading& r) const {
    return r.temperature_c >= temperature_min_c && r.temperature_c <= temperature_max_c && r.humidity_pct >= humidity_min_pct &&
           r.humidity_pct <= humidity_max_pct;
  }
};

struct Station {
  std::string id;        ///< "virtual-1"
  std::string name;      ///< "Virtual station 1"
  std::string kind;      ///< "virtual" or "hardware"
  std::vector<DeviceInfo> devices;

  double latitude_rad = 0;   ///< the lab's latitude (earth rate on the vertical axis)
  double longitude_rad = 0;  ///< where the default simulator scenario starts
  double height_m = 0;
  /// The lab's measured g [m/s²]; empty: WGS-84 normal gravity at the station.
  std::optional<double> measured_g_mps2;
  /// The simulator's truth as a reference (1σ): the Type B inputs of the
  /// navigation results. Defaults: position 0.01 m per axis (§6.3.2, the
  /// pseudorange error), velocity 0.001 m/s, attitude 0.001°, time tags 1 µs.
  core::NavReferenceUncertainty simulator_truth_uncertainty = [] {
    core::NavReferenceUncertainty u;
    u.position_enu_m = Eigen::Vector3d::Constant(0.01);
    u.velocity_enu_mps = Eigen::Vector3d::Constant(0.001);
    u.attitude_rad = Eigen::Vector3d::Constant(0.001 * 3.14159265358979323846 / 180.0);
    u.time_tag_s = 1e-6;
    return u;
  }();
  /// The turntable standard's rate accuracy (its certificate), for Type B terms.
  core::TurntableRateAccuracy rate_accuracy = core::TurntableRateAccuracy::specification_default();
  /// Inner-axis rate limit [rad/s], checked at job creation (§6.3.1: 400 °/s).
  double inner_rate_limit_radps = 0;

  std::function<std::unique_ptr<drivers::Turntable>()> make_turntable;
  std::function<std::unique_ptr<drivers::TerminalLink>()> make_terminal;
  std::shared_ptr<drivers::Fixture> fixture;
  /// The GNSS/INS simulator (empty when the station has none).
  std::function<std::unique_ptr<drivers::NavSimulator>()> make_simulator;
  /// The terminal's SDK control link (its IMU source and output), empty when none.
  std::function<std::unique_ptr<drivers::TerminalControl>()> make_terminal_control;
  /// The lab's temperature and humidity sensor (empty when the station has
  /// none: the readings are then entered with the job or while it holds).
  std::function<std::unique_ptr<drivers::EnvironmentSensor>()> make_environment_sensor;
  EnvironmentLimits environment_limits;
  /// Called with true when a job connects the first of the station's devices
  /// and with false when it releases them (empty: nothing to do). A virtual
  /// station runs its clock at its virtual speed only while a job uses it.
  std::function<void(bool in_use)> devices_in_use;
  /// The terminal's raw IMU output rate [Hz], restored after a simulator item.
  double terminal_imu_rate_hz = 200;

  /// Published validation truth of a virtual station (its configured error
  /// model, as JSON text), empty for hardware.
  std::string validation_truth_json;
};

}  // namespace navcal::server::jobs
