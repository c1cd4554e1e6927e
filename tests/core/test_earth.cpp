// Earth rotation and WGS-84 normal gravity (earth.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "navcal/core/earth.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {
namespace {

// Guards: the WGS-84 normal gravity formula (NIMA TR8350.2 eq. 4-1 values
// γ_e = 9.7803253359, γ_p = 9.8321849379 m/s²) at the ellipsoid.
TEST(Earth, NormalGravityEquatorAndPole) {
  EXPECT_NEAR(normal_gravity_mps2(0.0, 0.0), 9.7803253359, 1e-6);
  EXPECT_NEAR(normal_gravity_mps2(kPi / 2, 0.0), 9.8321849379, 1e-6);
  EXPECT_NEAR(normal_gravity_mps2(-kPi / 2, 0.0), 9.8321849379, 1e-6);
  // Symmetric about the equator.
  EXPECT_NEAR(normal_gravity_mps2(deg_to_rad(-34.0), 0.0), normal_gravity_mps2(deg_to_rad(34.0), 0.0), 1e-12);
}

// Guards: gravity decreases with height by the free-air gradient ≈ 3.086e-6 s⁻²
// (so that a sign error in the height argument shows up).
TEST(Earth, NormalGravityDecreasesWithHeight) {
  for (double lat_deg : {0.0, 30.0, 45.0, 60.0, 89.0}) {
    const double lat = deg_to_rad(lat_deg);
    const double g0 = normal_gravity_mps2(lat, 0.0);
    const double g100 = normal_gravity_mps2(lat, 100.0);
    EXPECT_LT(g100, g0) << lat_deg;
    EXPECT_NEAR((g0 - g100) / 100.0, 3.086e-6, 0.02e-6) << lat_deg;
    EXPECT_GT(normal_gravity_mps2(lat, -100.0), g0) << lat_deg;
  }
  // Mid-latitude value for a lab at 45°, 50 m (9.806199 − 50·3.086e-6).
  EXPECT_NEAR(normal_gravity_mps2(deg_to_rad(45.0), 50.0), 9.806199 - 50 * 3.086e-6, 2e-6);
}

// Guards: out-of-range and non-finite latitude/height throw instead of
// returning garbage.
TEST(Earth, NormalGravityRejectsBadInput) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(normal_gravity_mps2(nan, 0.0), std::invalid_argument);
  EXPECT_THROW(normal_gravity_mps2(kPi / 2 + 1e-9, 0.0), std::invalid_argument);
  EXPECT_THROW(normal_gravity_mps2(0.0, nan), std::invalid_argument);
  EXPECT_THROW(normal_gravity_mps2(0.0, std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_THROW(normal_gravity_mps2(0.0, 2e5), std::invalid_argument);
}

// Guards: ω_ie in ENU is (0, ω cosφ, ω sinφ): no east part, up part positive in the north.
TEST(Earth, EarthRateEnu) {
  const Eigen::Vector3d eq = earth_rate_enu_radps(0.0);
  EXPECT_DOUBLE_EQ(eq.x(), 0.0);
  EXPECT_DOUBLE_EQ(eq.y(), kEarthRate_radps);
  EXPECT_NEAR(eq.z(), 0.0, 1e-20);
  const double lat = deg_to_rad(30.0);
  const Eigen::Vector3d w = earth_rate_enu_radps(lat);
  EXPECT_NEAR(w.y(), kEarthRate_radps * std::sqrt(3.0) / 2.0, 1e-18);
  EXPECT_NEAR(w.z(), kEarthRate_radps * 0.5, 1e-18);
  EXPECT_NEAR(w.norm(), kEarthRate_radps, 1e-18);
  EXPECT_LT(earth_rate_enu_radps(-lat).z(), 0.0);
  // Vertical component at 30° N in °/h: 15.041067·sin 30° = 7.5205335.
  EXPECT_NEAR(radps_to_dph(w.z()), 7.5205335, 1e-6);
}

}  // namespace
}  // namespace navcal::core
