#pragma once
// The scenario S.json (Appendix C trajectory) and the IMU error model E.json, as
// `navcal scenario`, the GSIM/1 LOAD and IMU_CONFIG commands and the virtual terminal read them
// (field lists below). Degrees, °/h,
// ppm, arc-seconds and mg at this edge; core::Scenario / core::ImuErrorModel
// in SI and radians. Unknown fields are refused (a typo must not silently
// leave an error term at zero). Errors throw ScenarioJsonError naming the source and
// the JSON path ("S.json: segments[2].duration_s must be > 0").
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/trajectory.hpp"

namespace navcal::drivers::formats {

/// A scenario or error-model document that cannot be read; the message names the
/// source and the JSON path.
struct ScenarioJsonError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// S.json: {"start": {"gps_week", "gps_tow_s"},
///          "initial": {"lat_deg", "lon_deg", "height_m", "speed_mps", "roll_deg", "pitch_deg", "heading_deg"},
///          "segments": [{"type": "accelerate|roll|pitch|heading", "duration_s", "change", "turns"?}]}
/// `change` is m/s for accelerate, degrees otherwise (750 = two turns + 30°);
/// the optional integer `turns` adds 360°·turns to an angle change.
/// Also runs core::validate, so a pitch reaching ±90° is refused naming the segment.
core::Scenario scenario_from_json(const std::string& text, const std::string& source);

/// E.json: {"seed"?, "gyro": {…}, "accel": {…}}, every field optional (0 when absent):
///  gyro:  scale_factor_ppm [3], bias_dph [3], misalignment_arcsec {yx, zx, xy, zy, xz, yz},
///         arw_dpsh (°/√h), bias_white_dph (per-sample σ), scale_factor_white_ppm (per-sample σ),
///         misalignment_white_arcsec (per-sample σ), bias_instability_dph (σ of the Gauss–Markov
///         bias), bias_instability_tau_s, rrw_dphsh (rate random walk, °/h/√h)
///  accel: scale_factor_ppm [3], bias_mg [3], misalignment_arcsec {…}, vrw_mpsh (m/s/√h),
///         bias_white_mg, scale_factor_white_ppm, misalignment_white_arcsec, bias_instability_mg,
///         bias_instability_tau_s, random_walk_mpssh (acceleration random walk, m/s²/√h)
/// `seed` (non-negative integer) is returned through `seed` when present.
core::ImuErrorModel imu_error_model_from_json(const std::string& text, const std::string& source,
                                              std::optional<std::uint64_t>& seed);

/// The E.json document of an error model (the inverse of imu_error_model_from_json,
/// without a seed): °/h, ppm, arc-seconds, mg at this edge. Round-trips to the
/// same model within floating-point rounding of the unit conversions.
std::string imu_error_model_to_json(const core::ImuErrorModel& m);

}  // namespace navcal::drivers::formats
