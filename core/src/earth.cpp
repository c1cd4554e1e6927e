#include "navcal/core/earth.hpp"

#include <GeographicLib/NormalGravity.hpp>
#include <cmath>
#include <stdexcept>

#include "navcal/core/units.hpp"

namespace navcal::core {

double normal_gravity_mps2(double lat_rad, double height_m) {
  if (!(std::abs(lat_rad) <= kPi / 2)) throw std::invalid_argument("latitude must be within ±90°");
  if (!std::isfinite(height_m) || height_m < -12000.0 || height_m > 100000.0)
    throw std::invalid_argument("height must be within −12 km…100 km");
  const GeographicLib::NormalGravity& g = GeographicLib::NormalGravity::WGS84();
  double gy = 0, gz = 0;
  // Gravity (gravitation + centrifugal) of the normal ellipsoid; magnitude.
  g.Gravity(rad_to_deg(lat_rad), height_m, gy, gz);
  return std::hypot(gy, gz);
}

Eigen::Vector3d earth_rate_enu_radps(double lat_rad) {
  return {0.0, kEarthRate_radps * std::cos(lat_rad), kEarthRate_radps * std::sin(lat_rad)};
}

}  // namespace navcal::core
