#pragma once
// Analysis of a turntable raw record (SPEC §7.2.2–7.2.4 and the accelerometer
// calibration): what `navcal analyze imu` calls. No I/O; SI and radians.
//
// Record conventions
// ==================
// A record is a list of rows in any order of steps; a step is every row with the
// same `step` name. Within a step, rows must have strictly increasing time (no
// sorting is done: an unsorted or duplicated time is an error, because it
// usually means two acquisitions were merged), and one `test` and one
// `orientation`. Rows of different steps may interleave.
//  * time_s: any time scale, seconds; only differences within a step are used.
//  * orientation: which body axis points up along the table axis (orientation.hpp).
//  * heading_rad: table azimuth ψ, clockwise seen from above; for +z up, 0 means
//    X east, Y north (turntable_estimators.hpp). Used for static steps (circular
//    mean over the step); ignored for rate steps, whose azimuth changes.
//  * rate_radps: table rate about local up, right-handed (positive =
//    counter-clockwise from above). Static steps (four_position, six_position)
//    must be at rest: |mean rate| ≤ TurntableAnalysisOptions::static_rate_tolerance_radps.
//  * gyro_radps, accel_mps2: the terminal's outputs in body axes, as output
//    (K ≈ 1 for a terminal that outputs rad/s and m/s²).
// The record holds the dwell after settling; no samples are discarded.
//
// What each test feeds:
//  * rate: gyro scale factor of the vertical axis v (ScaleFactorEstimator; true input
//    Ω = s·(ω̄_t + ω_ie sin φ), s = vertical_sign, including the earth-rate
//    component along the axis) and the misalignments L_iv (i ≠ v). Each step is
//    averaged over the largest whole number of table turns from its first sample
//    (whole_turn_mean); a step with less than one turn is used whole and the
//    horizontal earth rate it leaves on the cross axes is a Type B term of L.
//  * four_position: gyro bias B_x, B_y, B_z (four_position_gyro_bias), using the
//    record's K and L when it holds them, nominal values with Type B otherwise.
//  * six_position: accelerometer six-position formulas (when the steps hold ±x,
//    ±y, ±z up, one step each) and the 12-parameter fit (all six_position steps;
//    several steps with one orientation, e.g. at several headings, are separate
//    points of the fit and are pooled for the six-position formulas).
//  * static: not used here (bias stability / Allan analysis); validated only.
//
// Presence rules (each result is std::optional; `notes` says why one is absent):
//  * gyro_scale_factor[v]: rate steps with v vertical at ≥ 3 distinct rates.
//  * gyro_misalignment: rate steps at ≥ 2 distinct rates for every axis.
//  * gyro_bias: any four_position step.
//  * accel_six_position: six_position steps covering all of ±x, ±y, ±z.
//  * accel_fit: any six_position step.
// Errors (std::invalid_argument, naming the step): non-finite numbers; unsorted or
// duplicated time within a step; an unknown orientation or test; a step with fewer
// than 2 rows; a step mixing tests or orientations; a static step with the table
// moving; four_position steps that do not give 4 distinct headings in one
// orientation; rate steps for an axis at a single rate; six_position steps that do
// not determine the 12-parameter fit; a site outside ±90° latitude.
#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "navcal/core/orientation.hpp"
#include "navcal/core/scale_factor.hpp"
#include "navcal/core/turntable_estimators.hpp"

namespace navcal::core {

enum class TurntableTest { Rate, FourPosition, SixPosition, Static };

/// "rate", "four_position", "six_position", "static" ↔ TurntableTest; parse gives
/// nullopt for anything else.
std::optional<TurntableTest> parse_turntable_test(std::string_view s);
std::string_view to_string(TurntableTest t);

struct TurntableRow {
  double time_s;
  std::string step;
  TurntableTest test;
  AxisUp orientation;
  double heading_rad;        ///< table azimuth, clockwise from above
  double rate_radps;         ///< table rate about up, right-handed
  Eigen::Vector3d gyro_radps;
  Eigen::Vector3d accel_mps2;
};

struct Site {
  double latitude_rad;                  ///< geodetic, north positive
  double height_m;                      ///< ellipsoidal
  std::optional<double> gravity_mps2;   ///< the lab's measured g; else WGS-84 normal gravity
};

struct TurntableAnalysisOptions {
  TurntableUncertaintyModel uncertainty;  ///< Type B inputs (defaults per SPEC §6)
  /// A four_position / six_position step whose |mean table rate| exceeds this is refused.
  double static_rate_tolerance_radps = dps_to_radps(0.01);
};

/// One step as used by the analysis (for the raw record and plots).
struct TurntableStepSummary {
  std::string step;
  TurntableTest test;
  AxisUp orientation;
  int rows = 0;
  int samples_used = 0;          ///< after whole-turn selection (rate steps)
  int turns = 0;                 ///< whole turns (rate steps)
  double heading_rad = 0.0;      ///< circular mean (static steps)
  double mean_rate_radps = 0.0;  ///< table rate over the samples used
  Eigen::Vector3d gyro_mean_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_std_of_mean_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_mean_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_std_of_mean_mps2 = Eigen::Vector3d::Zero();
};

struct TurntableAnalysis {
  std::array<std::optional<ScaleFactorResult>, 3> gyro_scale_factor;  ///< per body axis x, y, z
  std::optional<GyroBias> gyro_bias;
  std::optional<MisalignmentAngles> gyro_misalignment;  ///< L_ij [rad]
  std::optional<AccelCalibration> accel_six_position;
  std::optional<AccelCalibration> accel_fit;            ///< 12-parameter least squares
  LocalGravity gravity{};
  std::vector<TurntableStepSummary> steps;   ///< in order of first appearance
  std::vector<std::string> notes;            ///< why an item is absent, which inputs were nominal
  static constexpr const char* kVersion = "turntable_analysis/1";
};

/// Runs every analysis the record supports (see the header comment).
TurntableAnalysis analyze_turntable(std::span<const TurntableRow> rows, const Site& site,
                                    const TurntableAnalysisOptions& options = {});

}  // namespace navcal::core
