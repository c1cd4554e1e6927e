#pragma once
// Earth models at the lab: rotation rate and WGS-84 normal gravity.
#include <Eigen/Core>

namespace navcal::core {

/// WGS-84 normal gravity magnitude [m/s^2] at geodetic latitude `lat_rad`
/// (−π/2…π/2) and ellipsoidal height `height_m`. Throws std::invalid_argument
/// outside the range or for non-finite input.
double normal_gravity_mps2(double lat_rad, double height_m);

/// Earth rate ω_ie expressed in the local ENU frame [rad/s]:
/// (0, ω_ie·cosφ, ω_ie·sinφ).
Eigen::Vector3d earth_rate_enu_radps(double lat_rad);

}  // namespace navcal::core
