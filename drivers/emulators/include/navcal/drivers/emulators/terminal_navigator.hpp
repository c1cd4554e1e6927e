#pragma once
// The virtual terminal's navigation: initial alignment, then a loosely coupled
// GNSS/INS filter (core::GnssInsFilter) on one IMU's increments, aided by the
// GNSS fixes it is given. SI units and radians; no I/O; not thread-safe (the
// terminal calls it under its own lock).
//
// Initial alignment (the terminal reports ALIGNING until it is done):
//   1. Level: roll and pitch from the mean specific force over the first
//      `level_s` (1 s) of increments — the terminal must be static, or moving at
//      constant velocity, then. The body "up" vector is the direction of that mean.
//   2. Heading, whichever comes first:
//      a. GNSS course (land vehicle, no side-slip): the first fix with velocity
//         and horizontal speed > `heading_speed_mps` (3 m/s) sets the heading to
//         the course over ground atan2(v_E, v_N); the level attitude found in 1
//         is carried to that moment by the gyro increments since (earth rate
//         neglected: seconds); position and velocity from that fix, moved from
//         the antenna to the IMU by the lever arm and to the IMU epoch with the
//         fix velocity, under a weak prior (10× the fix's 1σ) that the same fix,
//         applied as the filter's first measurement, then tightens.
//      b. Gyrocompassing at rest: `gyrocompass_s` (60 s) of increments during
//         which every 1-s block is static (mean rate below 0.1 °/s, mean specific
//         force within 0.1 m/s² of its norm's window mean and within 2 mrad of its
//         direction, GNSS speed, if any, below 0.5 m/s). Up from the mean specific
//         force over the window, north from the horizontal part of the mean rate
//         (the earth rate's horizontal component points north). Position from the
//         last fix, or the configured fallback position (the lab) when there was
//         none; velocity zero (a fix within 50 ms is then applied as the first
//         measurement). A block that is not static restarts the window.
//   Then the filter is started at the time of the last increment, with initial
//   1σ from how the alignment was made and IMU noise from the filter IMU model
//   (gnss_ins_noise_from at the mean increment rate seen so far).
// After alignment each increment is a filter prediction and each fix (within
// the filter's time window of the filter time) a measurement update; a fix or
// increment the filter refuses is counted, never thrown to the caller.
// Height hold: while inertial-only (an outage, or no GNSS at all) the filter
// takes, every `height_hold_interval_s`, the IMU height it had after the last
// applied fix (or at the start, without one) as a height measurement of 1σ
// `height_hold_sigma_m` (GnssInsFilter::update_height), as a terminal without a
// barometer holds its vertical channel; the horizontal drift is left to the IMU.
// 0 turns the hold off, and the vertical error then grows about e-fold every
// 10 min (after an hour, kilometres to tens of kilometres with a tactical IMU).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <utility>

#include "navcal/core/gnss_ins_filter.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/emulators/simulator_feed.hpp"

namespace navcal::drivers::emulators {

/// What the terminal's navigation is doing, as the SDK STATUS reply names it.
enum class TerminalNavMode : std::uint8_t {
  Aligning,  ///< initial alignment not finished: no solution
  Inertial,  ///< navigating without GNSS (never had it, or an outage)
  Gnss,      ///< aided by a single-point or differential fix
  Rtk,       ///< aided by an RTK (float or fixed) fix
};
/// "ALIGNING", "INERTIAL", "GNSS", "RTK".
std::string_view to_string(TerminalNavMode m);

/// A tactical-grade IMU as the filter expects it by default: gyro bias 1 °/h,
/// ARW 0.1 °/√h, bias instability 0.3 °/h (τ 600 s); accelerometer bias 0.3 mg,
/// VRW 0.03 m/s/√h, bias instability 0.05 mg (τ 600 s).
core::ImuErrorModel tactical_imu_model();

struct TerminalNavConfig {
  /// The grade of IMU the filter is tuned for: its noise densities and drifting
  /// bias give the filter's process noise, its constant biases the initial bias 1σ.
  core::ImuErrorModel filter_imu = tactical_imu_model();
  Eigen::Vector3d lever_arm_b_m = Eigen::Vector3d::Zero();  ///< IMU → GNSS antenna, body frame [m]
  double level_s = 1.0;            ///< levelling interval [s] (> 0)
  double gyrocompass_s = 60.0;     ///< static interval for gyrocompassing [s] (≥ level_s)
  double heading_speed_mps = 3.0;  ///< speed above which the GNSS course gives the heading [m/s] (> 0)
  /// Height hold during an outage: 1σ [m] (0 = off, else within (0, 10000]) and
  /// the interval between hold measurements [s] (within (0, 60]).
  double height_hold_sigma_m = 5.0;
  double height_hold_interval_s = 1.0;
  /// Position used when gyrocompassing without any fix (the lab).
  double fallback_lat_rad = 0.0;
  double fallback_lon_rad = 0.0;
  double fallback_height_m = 0.0;
};

/// Throws std::invalid_argument naming the field.
void validate(const TerminalNavConfig& c);

/// The part of an increment before `t_split` and the part after it, assuming a
/// constant rate and specific force over the interval. Requires
/// inc.t − dt < t_split < inc.t.
std::pair<core::ImuIncrement, core::ImuIncrement> split_increment(const core::ImuIncrement& inc, core::GpsTimeNs t_split);

/// One output epoch of the navigation.
struct TerminalNavOutput {
  core::NavEpoch epoch;  ///< t = time of the last increment; position, velocity, attitude NaN while aligning
  TerminalNavMode mode = TerminalNavMode::Aligning;
  /// 1σ from the filter covariance (NaN while aligning): ENU position [m], ENU
  /// velocity [m/s], attitude error about E, N, U [rad].
  Eigen::Vector3d sigma_position_enu_m = Eigen::Vector3d::Constant(core::NavEpoch::kNaN);
  Eigen::Vector3d sigma_velocity_enu_mps = Eigen::Vector3d::Constant(core::NavEpoch::kNaN);
  Eigen::Vector3d sigma_attitude_rad = Eigen::Vector3d::Constant(core::NavEpoch::kNaN);
  double seconds_since_fix = core::NavEpoch::kNaN;
};

class TerminalNavigator {
 public:
  /// Validates the config (std::invalid_argument).
  explicit TerminalNavigator(TerminalNavConfig cfg);
  ~TerminalNavigator();
  TerminalNavigator(TerminalNavigator&&) noexcept;
  TerminalNavigator& operator=(TerminalNavigator&&) noexcept;

  /// Back to the start of the alignment (forgets the filter and every fix).
  void reset();
  /// One IMU increment. An increment that does not end after the last one is
  /// ignored (counted as stale); one the filter refuses is counted.
  void add_imu(const core::ImuIncrement& inc);
  /// One GNSS fix (used for alignment, then as a measurement).
  void add_gnss(const GnssObservation& obs);

  TerminalNavMode mode() const;
  /// The state at the time of the last increment (and whether it is aligned).
  /// Without `with_sigmas` the 1σ stay NaN: they take the covariance to the
  /// increment's time, most of an output epoch's cost, and only some output
  /// formats carry them.
  TerminalNavOutput output(bool with_sigmas = true) const;
  /// Time of the last increment accepted; nullopt before the first.
  std::optional<core::GpsTimeNs> time() const;
  /// The filter once aligned (nullptr before).
  const core::GnssInsFilter* filter() const;

  std::uint64_t fixes_applied() const;
  std::uint64_t fixes_refused() const;   ///< refused by the filter (time window, bad values)
  std::uint64_t stale_increments() const;
  std::uint64_t refused_increments() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers::emulators
