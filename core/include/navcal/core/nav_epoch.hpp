#pragma once
// One epoch of a navigation record (terminal output, reference or truth), in SI
// and radians. Fields a format does not carry are NaN (or -1 for counts).
//
// Conventions (navcal's one statement of them; see frames.hpp for C_b_n):
//   navigation frame ENU; velocity v_enu_mps = (east, north, up);
//   heading: angle of body X from true north, positive toward east, [0, 2π);
//   pitch: nose up positive, [−π/2, π/2]; roll: right side down positive, (−π, π].
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <string_view>

#include "navcal/core/time.hpp"

namespace navcal::core {

/// The solution type a terminal reports for an epoch.
enum class NavSolution : std::uint8_t {
  Unknown,       ///< the format does not say
  None,          ///< no solution (not initialised, invalid)
  InertialOnly,  ///< dead reckoning: no GNSS (an outage)
  Single,        ///< GNSS single point (or GNSS/INS with it)
  Dgnss,         ///< differential
  RtkFloat,
  RtkFixed,
};

/// The names of the solutions as records and the command line write them:
/// "unknown", "none", "inertial", "single", "dgnss", "rtk-float", "rtk-fixed".
constexpr std::string_view to_string(NavSolution s) {
  switch (s) {
    case NavSolution::Unknown: return "unknown";
    case NavSolution::None: return "none";
    case NavSolution::InertialOnly: return "inertial";
    case NavSolution::Single: return "single";
    case NavSolution::Dgnss: return "dgnss";
    case NavSolution::RtkFloat: return "rtk-float";
    case NavSolution::RtkFixed: return "rtk-fixed";
  }
  return "unknown";
}
/// Inverse of to_string (case-sensitive); nullopt for another name.
constexpr std::optional<NavSolution> parse_nav_solution(std::string_view name) {
  for (NavSolution s : {NavSolution::Unknown, NavSolution::None, NavSolution::InertialOnly, NavSolution::Single,
                        NavSolution::Dgnss, NavSolution::RtkFloat, NavSolution::RtkFixed})
    if (to_string(s) == name) return s;
  return std::nullopt;
}

struct NavEpoch {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  GpsTimeNs t = 0;                 ///< time tag, ns since the GPS epoch (GPST)
  double lat_rad = kNaN;           ///< geodetic latitude (WGS-84)
  double lon_rad = kNaN;           ///< longitude
  double height_m = kNaN;          ///< ellipsoidal height (or MSL where the format says so; see source)
  Eigen::Vector3d v_enu_mps{kNaN, kNaN, kNaN};
  double heading_rad = kNaN;
  double pitch_rad = kNaN;
  double roll_rad = kNaN;
  NavSolution solution = NavSolution::Unknown;
  int satellites = -1;             ///< used in the solution; -1 when absent
  double pdop = kNaN;
  /// Host clocks when a link received the epoch (0 when it did not come over a
  /// link, e.g. read from a file): monotonic ns, and system (UTC) ns since 1970.
  std::int64_t host_steady_ns = 0;
  std::int64_t host_system_ns = 0;

  bool has_position() const { return lat_rad == lat_rad && lon_rad == lon_rad && height_m == height_m; }
  bool has_velocity() const { return v_enu_mps.allFinite(); }
  bool has_attitude() const { return heading_rad == heading_rad && pitch_rad == pitch_rad && roll_rad == roll_rad; }
};

}  // namespace navcal::core
