#pragma once
// Units and physical constants used inside navcal::core.
//
// Convention: everything inside core is SI and radians (rad, rad/s, m/s^2, s).
// Degrees, deg/h, ppm and arc-seconds exist only at the edges (parsers, API,
// reports) and always carry the unit in the identifier (`bias_dph`,
// `rate_dps`, `angle_arcsec`). These helpers are the one place the factors live.
#include <numbers>

namespace navcal::core {

inline constexpr double kPi = std::numbers::pi;

/// WGS-84 earth rotation rate ω_ie [rad/s] (= 15.041067 °/h).
inline constexpr double kEarthRate_radps = 7.2921151467e-5;

inline constexpr double deg_to_rad(double deg) { return deg * (kPi / 180.0); }
inline constexpr double rad_to_deg(double rad) { return rad * (180.0 / kPi); }

/// °/s ↔ rad/s
inline constexpr double dps_to_radps(double dps) { return deg_to_rad(dps); }
inline constexpr double radps_to_dps(double radps) { return rad_to_deg(radps); }

/// °/h ↔ rad/s
inline constexpr double dph_to_radps(double dph) { return deg_to_rad(dph) / 3600.0; }
inline constexpr double radps_to_dph(double radps) { return rad_to_deg(radps) * 3600.0; }

/// arc-seconds ↔ rad
inline constexpr double arcsec_to_rad(double arcsec) { return deg_to_rad(arcsec / 3600.0); }
inline constexpr double rad_to_arcsec(double rad) { return rad_to_deg(rad) * 3600.0; }

/// Angle random walk: °/√h ↔ rad/√s  (1 °/√h = deg_to_rad(1)/60 rad/√s).
inline constexpr double dpsh_to_radpssqrt(double dpsh) { return deg_to_rad(dpsh) / 60.0; }
inline constexpr double radpssqrt_to_dpsh(double v) { return rad_to_deg(v) * 60.0; }

/// Dimensionless ratio ↔ parts per million.
inline constexpr double ratio_to_ppm(double r) { return r * 1e6; }
inline constexpr double ppm_to_ratio(double ppm) { return ppm * 1e-6; }

/// Standard gravity, used only to convert "g" units of terminal outputs [m/s^2].
inline constexpr double kStandardGravity_mps2 = 9.80665;

}  // namespace navcal::core
