#pragma once
// NovAtel OEM ASCII logs: INSPVAA, INSPVAXA, RAWIMUA, CORRIMUDATAA.
//   #NAMEA,port,sequence,idle%,time status,week,seconds,rx status,reserved,sw version;data,…*crc32
// The CRC is NovAtel's CRC-32 (polynomial 0xEDB88320 reflected, initial value
// 0, no final XOR — not zlib's crc32) over the bytes between '#' and '*'
// exclusive, written as eight hex digits.
//
// Frames and units on output: NavEpoch in ENU, radians (NovAtel azimuth is
// heading, its roll is right side down positive, its pitch nose up positive:
// the same convention as navcal). INSPVA carries ellipsoidal height; INSPVAX
// carries MSL height and undulation, so ellipsoidal = MSL + undulation.
// IMU logs are in the IMU body frame of the log (x right, y forward, z up for
// CORRIMUDATA; RAWIMU's z, −y, x order is undone here).
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/formats/parse_result.hpp"

namespace navcal::drivers::formats {

/// NovAtel CRC-32 of `data` (see above). crc32_novatel("123456789") = 0x2DFD2D88.
std::uint32_t crc32_novatel(std::string_view data);

/// A checked NovAtel ASCII log split into its parts (views into the line:
/// keep the line alive while the log is used).
struct NovatelLog {
  std::string_view name;         ///< e.g. "INSPVAXA"
  std::string_view header;       ///< header fields after the name (port … sw version)
  std::string_view data;         ///< the fields after ';'
  long week = 0;                 ///< header GPS week
  std::int64_t tow_ns = 0;       ///< header seconds of week [ns]
  std::string_view time_status;  ///< "FINESTEERING", "UNKNOWN", …
};

/// Checks '#', the ';' header separator and the '*crc32', and parses the
/// header time. Terminator characters at the end are tolerated.
Parsed<NovatelLog> check_novatel(std::string_view line);

/// Formats a log from its text between '#' and '*': "#" + body + "*" + crc + "\r\n".
std::string novatel_frame(std::string_view body);

/// INS status / position type → solution. INS states before navigation
/// (inactive, aligning, waiting…) give None; INS_SOLUTION_FREE (GNSS rejected)
/// gives InertialOnly. Position types: INS → InertialOnly, INS_PSRSP → Single,
/// INS_PSRDIFF and INS_SBAS → Dgnss, INS_RTKFLOAT → RtkFloat, INS_RTKFIXED →
/// RtkFixed, INS_PPP* → Single, NONE → None.
core::NavSolution solution_from_ins_status(std::string_view ins_status);
core::NavSolution solution_from_position_type(std::string_view pos_type);

/// INSPVAA (time from the data fields) and INSPVAXA (time from the header).
/// NavEpoch::solution: from the INS status (INSPVA) or the position type unless
/// the INS status says there is no solution (INSPVAX).
Parsed<core::NavEpoch> parse_inspva(const NovatelLog& log);
Parsed<core::NavEpoch> parse_inspvax(const NovatelLog& log);

/// Conversion of the IMU logs, whose values depend on the IMU model:
/// RAWIMU holds raw counts of angle and velocity increments, CORRIMUDATA holds
/// increments per sample (OEM6/7 "rad/sample", "m/s/sample").
struct NovatelImuScale {
  double gyro_rad_per_lsb = 0.0;    ///< RAWIMU gyro scale (angle increment per count) [rad]
  double accel_mps_per_lsb = 0.0;   ///< RAWIMU accelerometer scale (velocity increment per count) [m/s]
  double data_rate_hz = 0.0;        ///< IMU data rate, turns increments into rates [Hz]
  bool corrimu_per_sample = true;   ///< false: CORRIMUDATA already holds rad/s and m/s² (e.g. CORRIMUS logs set so)
};

/// RAWIMUA: week, seconds, IMU status, z accel, −y accel, x accel, z gyro, −y gyro, x gyro.
/// Unsupported unless the scale factors and data rate are given.
Parsed<core::ImuSample> parse_rawimu(const NovatelLog& log, const NovatelImuScale& scale);
/// CORRIMUDATAA: week, seconds, pitch rate (x), roll rate (y), yaw rate (z),
/// lateral (x), longitudinal (y), vertical (z) acceleration.
Parsed<core::ImuSample> parse_corrimudata(const NovatelLog& log, const NovatelImuScale& scale);

// ---------------------------------------------------------------- output

/// The INS status and position type a terminal writes for a solution, chosen
/// so that parse_inspvax gives the same solution back: None → INS_ALIGNING /
/// NONE; InertialOnly → INS_SOLUTION_GOOD / INS; Single → INS_PSRSP; Dgnss →
/// INS_PSRDIFF; RtkFloat → INS_RTKFLOAT; RtkFixed → INS_RTKFIXED; Unknown →
/// INS_SOLUTION_GOOD / INS_PSRSP.
std::string_view ins_status_for(core::NavSolution s);
std::string_view position_type_for(core::NavSolution s);

/// The INSPVAX fields a NavEpoch does not carry.
struct InspvaxExtra {
  std::string_view ins_status = "INS_SOLUTION_GOOD";
  std::string_view pos_type = "INS_PSRSP";
  std::string_view time_status = "FINESTEERING";
  double undulation_m = 0.0;  ///< geoid above ellipsoid; the height field is MSL = ellipsoidal − undulation
  Eigen::Vector3d sigma_position_enu_m = Eigen::Vector3d::Zero();    ///< 1σ east, north, up [m]
  Eigen::Vector3d sigma_velocity_enu_mps = Eigen::Vector3d::Zero();  ///< 1σ east, north, up [m/s]
  double sigma_roll_rad = 0.0, sigma_pitch_rad = 0.0, sigma_azimuth_rad = 0.0;
};

/// Formats an epoch as an #INSPVAXA log with its CRC and "\r\n": header time
/// (week, seconds with 3 decimals) from e.t, then INS status, position type,
/// lat/lon (11 decimals, degrees), MSL height and undulation (4), north, east,
/// up velocity (4), roll, pitch, azimuth (9, degrees), the twelve σ (4; NaN
/// written as 0), extended solution status 0 and time since update 0. Fields a
/// record cannot leave empty are written as 0 when the epoch has them NaN (a
/// terminal before its first solution, which the INS status then says).
/// parse_inspvax(check_novatel(line)) gives e back to the written precision.
std::string format_inspvaxa(const core::NavEpoch& e, const InspvaxExtra& extra = {});

}  // namespace navcal::drivers::formats
