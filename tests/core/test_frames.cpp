// Frames (SPEC Appendix C): navcal's convention, the draft's (C.1), geodesy.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/units.hpp"

using namespace navcal::core;

namespace {

const Eigen::Vector3d kEast(1, 0, 0), kNorth(0, 1, 0), kUp(0, 0, 1);
const Eigen::Vector3d kForward(1, 0, 0), kLeft(0, 1, 0), kBodyUp(0, 0, 1);

EulerAngles deg(double h, double p, double r) { return {deg_to_rad(h), deg_to_rad(p), deg_to_rad(r)}; }

double angle_diff(double a, double b) { return std::abs(wrap_pi(a - b)); }

}  // namespace

// Guards the meaning of each angle's sign (SPEC "Frames").
TEST(Frames, LevelHeadingZeroPointsNorthWithLeftWestAndUpUp) {
  const Eigen::Matrix3d C = C_b_n_from_euler(deg(0, 0, 0));
  EXPECT_TRUE((C * kForward).isApprox(kNorth, 1e-15));
  EXPECT_TRUE((C * kLeft).isApprox(-kEast, 1e-15));
  EXPECT_TRUE((C * kBodyUp).isApprox(kUp, 1e-15));
}

TEST(Frames, PositiveHeadingTurnsTheNoseTowardEast) {
  const Eigen::Vector3d x = C_b_n_from_euler(deg(30, 0, 0)) * kForward;
  EXPECT_GT(x.x(), 0.0);
  EXPECT_NEAR(x.x(), std::sin(deg_to_rad(30)), 1e-15);
  EXPECT_NEAR(x.y(), std::cos(deg_to_rad(30)), 1e-15);
  EXPECT_TRUE((C_b_n_from_euler(deg(90, 0, 0)) * kForward).isApprox(kEast, 1e-15));
}

TEST(Frames, PositivePitchIsNoseUp) {
  const Eigen::Vector3d x = C_b_n_from_euler(deg(123, 10, 0)) * kForward;
  EXPECT_NEAR(x.z(), std::sin(deg_to_rad(10)), 1e-15);
  EXPECT_GT(x.z(), 0.0);
}

TEST(Frames, PositiveRollIsRightSideDown) {
  const Eigen::Matrix3d C = C_b_n_from_euler(deg(40, 0, 10));
  const Eigen::Vector3d right = C * (-kLeft);
  EXPECT_LT(right.z(), 0.0);
  EXPECT_NEAR(right.z(), -std::sin(deg_to_rad(10)), 1e-15);
  // Roll does not move the nose.
  EXPECT_NEAR((C * kForward).z(), 0.0, 1e-15);
}

TEST(Frames, EulerOrderIsHeadingThenPitchThenRoll) {
  const EulerAngles e = deg(200, -25, 70);
  const Eigen::Matrix3d expected =
      (Eigen::AngleAxisd(kPi / 2 - e.heading_rad, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(-e.pitch_rad, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(e.roll_rad, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  EXPECT_TRUE(C_b_n_from_euler(e).isApprox(expected, 1e-14));
}

TEST(Frames, EulerMatrixAndQuaternionRoundTrip) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> heading(-4 * kPi, 4 * kPi), pitch(-1.55, 1.55), roll(-3 * kPi, 3 * kPi);
  for (int i = 0; i < 2000; ++i) {
    const EulerAngles e{heading(rng), pitch(rng), roll(rng)};
    const Eigen::Matrix3d C = C_b_n_from_euler(e);
    ASSERT_NEAR(C.determinant(), 1.0, 1e-12);
    ASSERT_TRUE((C * C.transpose()).isIdentity(1e-12));
    const EulerAngles back = euler_from_C_b_n(C);
    ASSERT_GE(back.heading_rad, 0.0);
    ASSERT_LT(back.heading_rad, 2 * kPi);
    ASSERT_GT(back.roll_rad, -kPi);
    ASSERT_LE(back.roll_rad, kPi);
    ASSERT_LT(angle_diff(back.heading_rad, e.heading_rad), 1e-11);
    ASSERT_NEAR(back.pitch_rad, e.pitch_rad, 1e-12);
    ASSERT_LT(angle_diff(back.roll_rad, e.roll_rad), 1e-11);
    const Eigen::Quaterniond q = q_b_n_from_euler(e);
    ASSERT_TRUE(q.toRotationMatrix().isApprox(C, 1e-12));
    const EulerAngles bq = euler_from_q_b_n(q);
    ASSERT_LT(angle_diff(bq.heading_rad, e.heading_rad), 1e-11);
    ASSERT_NEAR(bq.pitch_rad, e.pitch_rad, 1e-12);
    ASSERT_LT(angle_diff(bq.roll_rad, e.roll_rad), 1e-11);
  }
}

TEST(Frames, VerticalNoseKeepsTheRotationWithRollZero) {
  for (double p : {90.0, -90.0}) {
    const Eigen::Matrix3d C = C_b_n_from_euler(deg(30, p, 20));
    const EulerAngles e = euler_from_C_b_n(C);
    EXPECT_EQ(e.roll_rad, 0.0);
    EXPECT_NEAR(e.pitch_rad, deg_to_rad(p), 1e-9);
    EXPECT_TRUE(C_b_n_from_euler(e).isApprox(C, 1e-9)) << "pitch " << p;
  }
}

// (C.1) of the draft, as printed, is the NED/FRD form of the same angles.
TEST(Frames, DraftC1IsTheNedFormOfTheSameAngles) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> a(-kPi, kPi), p(-1.5, 1.5);
  for (int i = 0; i < 500; ++i) {
    const double psi = a(rng), theta = p(rng), phi = a(rng);
    const Eigen::Matrix3d C1 = draft_c1_matrix(psi, theta, phi);
    // The printed matrix is R_z(ψ)R_y(θ)R_x(φ).
    const Eigen::Matrix3d rz_ry_rx = (Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ()) *
                                      Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitY()) *
                                      Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitX()))
                                         .toRotationMatrix();
    ASSERT_TRUE(C1.isApprox(rz_ry_rx, 1e-13));
    const Eigen::Matrix3d C = C_b_n_from_draft_c1(C1);
    ASSERT_TRUE(C.isApprox(C_b_n_from_euler({psi, theta, phi}), 1e-13));
    ASSERT_TRUE(draft_c1_from_C_b_n(C).isApprox(C1, 1e-13));
    // The usual NED extraction from (C.1) gives the same angles back.
    ASSERT_NEAR(wrap_pi(std::atan2(C1(1, 0), C1(0, 0)) - psi), 0.0, 1e-12);
    ASSERT_NEAR(-std::asin(C1(2, 0)), theta, 1e-12);
    ASSERT_NEAR(wrap_pi(std::atan2(C1(2, 1), C1(2, 2)) - phi), 0.0, 1e-12);
    // A body vector maps consistently through both conventions.
    const Eigen::Vector3d v_flu(0.3, -1.2, 0.7);
    const Eigen::Vector3d v_ned = C1 * frd_from_flu(v_flu);
    const Eigen::Vector3d v_enu = C * v_flu;
    ASSERT_TRUE(Eigen::Vector3d(v_ned.y(), v_ned.x(), -v_ned.z()).isApprox(v_enu, 1e-13));
  }
}

// The Appendix D sample (sbgCenter, Roll −1.773 Pitch 9.946 Yaw 154.857 in degrees):
// heading/pitch/roll read back from either matrix are the recorded ones.
TEST(Frames, AppendixDSampleAnglesRoundTripThroughC1) {
  const double roll = deg_to_rad(-1.773), pitch = deg_to_rad(9.946), yaw = deg_to_rad(154.857);
  const Eigen::Matrix3d C = C_b_n_from_draft_c1(draft_c1_matrix(yaw, pitch, roll));
  const EulerAngles e = euler_from_C_b_n(C);
  EXPECT_NEAR(rad_to_deg(e.heading_rad), 154.857, 1e-9);
  EXPECT_NEAR(rad_to_deg(e.pitch_rad), 9.946, 1e-9);
  EXPECT_NEAR(rad_to_deg(e.roll_rad), -1.773, 1e-9);
  // Nose up 9.946°, heading south-south-east: north component negative, east positive.
  const Eigen::Vector3d x = C * kForward;
  EXPECT_GT(x.z(), 0.0);
  EXPECT_LT(x.y(), 0.0);
  EXPECT_GT(x.x(), 0.0);
}

TEST(Frames, WrapRanges) {
  EXPECT_DOUBLE_EQ(wrap_two_pi(-0.5), 2 * kPi - 0.5);
  EXPECT_DOUBLE_EQ(wrap_two_pi(2 * kPi), 0.0);
  EXPECT_GE(wrap_two_pi(-1e-300), 0.0);
  EXPECT_LT(wrap_two_pi(-1e-300), 2 * kPi);
  EXPECT_DOUBLE_EQ(wrap_pi(kPi), kPi);
  EXPECT_DOUBLE_EQ(wrap_pi(-kPi), kPi);
  EXPECT_NEAR(wrap_pi(deg_to_rad(750)), deg_to_rad(30), 1e-12);
  EXPECT_NEAR(wrap_pi(deg_to_rad(-190)), deg_to_rad(170), 1e-12);
}

TEST(Frames, RotationVectorQuaternionAndSkew) {
  for (const Eigen::Vector3d& r : {Eigen::Vector3d(1e-9, -2e-9, 3e-9), Eigen::Vector3d(1e-4, 2e-4, -5e-5),
                                  Eigen::Vector3d(0.3, -1.1, 2.0)}) {
    const Eigen::Quaterniond q = quaternion_from_rotation_vector(r);
    const Eigen::Quaterniond ref(Eigen::AngleAxisd(r.norm(), r.normalized()));
    EXPECT_NEAR(q.angularDistance(ref), 0.0, 1e-15);
    EXPECT_NEAR(q.norm(), 1.0, 1e-15);
  }
  const Eigen::Vector3d a(1, -2, 3), b(-0.5, 4, 2);
  EXPECT_TRUE((skew(a) * b).isApprox(a.cross(b)));
}

TEST(Geodesy, RadiiAtEquatorAndPole) {
  const double a = wgs84_a_m(), e2 = wgs84_e2();
  EXPECT_NEAR(a, 6378137.0, 1e-9);
  EXPECT_NEAR(e2, 6.69437999014e-3, 1e-13);
  const RadiiOfCurvature eq = radii_of_curvature(0.0);
  EXPECT_NEAR(eq.prime_vertical_m, a, 1e-6);
  EXPECT_NEAR(eq.meridian_m, a * (1 - e2), 1e-6);
  const RadiiOfCurvature pole = radii_of_curvature(kPi / 2);
  EXPECT_NEAR(pole.meridian_m, pole.prime_vertical_m, 1e-6);
  EXPECT_NEAR(pole.prime_vertical_m, a / std::sqrt(1 - e2), 1e-6);
}

TEST(Geodesy, TransportRateAndGeodeticRates) {
  const double lat = deg_to_rad(40), h = 1000;
  const RadiiOfCurvature r = radii_of_curvature(lat);
  const Eigen::Vector3d v(30, -20, 5);
  const Eigen::Vector3d w = omega_en_n_radps(lat, h, v);
  EXPECT_NEAR(w.x(), 20 / (r.meridian_m + h), 1e-18);
  EXPECT_NEAR(w.y(), 30 / (r.prime_vertical_m + h), 1e-18);
  EXPECT_NEAR(w.z(), 30 * std::tan(lat) / (r.prime_vertical_m + h), 1e-18);
  const Eigen::Vector3d g = geodetic_rates(lat, h, v);
  EXPECT_NEAR(g.x(), -20 / (r.meridian_m + h), 1e-18);
  EXPECT_NEAR(g.y(), 30 / ((r.prime_vertical_m + h) * std::cos(lat)), 1e-18);
  EXPECT_EQ(g.z(), 5);
  // Earth rate in ENU has no east component and the right magnitude.
  const Eigen::Vector3d wie = earth_rate_enu_radps(lat);
  EXPECT_NEAR(wie.norm(), kEarthRate_radps, 1e-18);
  EXPECT_EQ(wie.x(), 0.0);
  EXPECT_TRUE(gravity_n_mps2(lat, h).isApprox(Eigen::Vector3d(0, 0, -normal_gravity_mps2(lat, h))));
}

TEST(Geodesy, EcefKnownPointsAndRoundTrip) {
  EXPECT_TRUE(ecef_from_geodetic({0, 0, 0}).isApprox(Eigen::Vector3d(6378137.0, 0, 0), 1e-15));
  const Eigen::Vector3d np = ecef_from_geodetic({kPi / 2, 0, 0});
  EXPECT_NEAR(np.z(), 6356752.314245, 1e-5);
  const Geodetic g{deg_to_rad(39.0), deg_to_rad(116.0), 70.0};
  const Geodetic back = geodetic_from_ecef(ecef_from_geodetic(g));
  EXPECT_NEAR(back.lat_rad, g.lat_rad, 1e-14);
  EXPECT_NEAR(back.lon_rad, g.lon_rad, 1e-14);
  EXPECT_NEAR(back.height_m, g.height_m, 1e-8);
  // The ENU axes at a point: up is the ellipsoid normal (the direction of ∂ECEF/∂h).
  const Eigen::Matrix3d R = C_enu_ecef(g.lat_rad, g.lon_rad);
  const Eigen::Vector3d dh = ecef_from_geodetic({g.lat_rad, g.lon_rad, g.height_m + 1.0}) - ecef_from_geodetic(g);
  EXPECT_TRUE(dh.isApprox(R.col(2), 1e-9));
  EXPECT_TRUE((R.transpose() * R).isIdentity(1e-14));
}

TEST(Geodesy, LocalEnuMatchesTheLocalAxesAndRoundTrips) {
  const Geodetic o{deg_to_rad(39.0), deg_to_rad(116.0), 70.0};
  const LocalEnu enu(o);
  EXPECT_TRUE(enu.enu_from_geodetic(o).isZero(1e-9));
  const RadiiOfCurvature r = radii_of_curvature(o.lat_rad);
  // 1e-5 rad north ≈ (M + h)·1e-5 m north.
  const Eigen::Vector3d n = enu.enu_from_geodetic({o.lat_rad + 1e-5, o.lon_rad, o.height_m});
  EXPECT_NEAR(n.y(), (r.meridian_m + o.height_m) * 1e-5, 1e-3);
  EXPECT_NEAR(n.x(), 0.0, 1e-9);
  const Eigen::Vector3d e = enu.enu_from_geodetic({o.lat_rad, o.lon_rad + 1e-5, o.height_m});
  EXPECT_NEAR(e.x(), (r.prime_vertical_m + o.height_m) * std::cos(o.lat_rad) * 1e-5, 1e-3);
  const Eigen::Vector3d p(1234.5, -678.9, 12.3);
  EXPECT_LT((enu.enu_from_geodetic(enu.geodetic_from_enu(p)) - p).norm(), 1e-8);
  EXPECT_THROW(LocalEnu({2.0, 0, 0}), std::invalid_argument);
}

TEST(Geodesy, NormalGravityCacheStaysWithin1e10OfTheModel) {
  NormalGravityCache cache;
  double lat = deg_to_rad(34.0), h = 400.0, worst = 0.0;
  // A path climbing and running north: 1 m and 0.1 m per step.
  for (int i = 0; i < 20000; ++i) {
    lat += 1.0 / 6.37e6;
    h += 0.1;
    worst = std::max(worst, std::abs(cache(lat, h) - normal_gravity_mps2(lat, h)));
  }
  EXPECT_LT(worst, 1e-10);
  EXPECT_GT(cache.anchors(), 100);   // it did re-anchor along 2 km of climb
  EXPECT_LT(cache.anchors(), 1000);  // but not at every step
  EXPECT_THROW(cache(0.0, 2e5), std::invalid_argument);
}
