// Strapdown mechanisation driven by the synthetic IMU of a trajectory.
#include <gtest/gtest.h>

#include <cmath>

#include "navcal/core/frames.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/strapdown.hpp"
#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"

using namespace navcal::core;

namespace {

struct Errors {
  double horizontal_m = 0, vertical_m = 0, velocity_mps = 0, attitude_rad = 0;
};

double horizontal_m(const NavState& s, const TruthEpoch& e) {
  const RadiiOfCurvature r = radii_of_curvature(e.lat_rad);
  return std::hypot((s.lat_rad - e.lat_rad) * (r.meridian_m + e.height_m),
                    wrap_pi(s.lon_rad - e.lon_rad) * (r.prime_vertical_m + e.height_m) * std::cos(e.lat_rad));
}

// Runs the mechanisation on the IMU of `s` (ideal unless `model` says otherwise)
// from the true initial state; returns the worst errors against the truth.
Errors run(const Scenario& s, double rate_hz, const ImuErrorModel& model = {}, StrapdownOptions options = {},
           NavState* last = nullptr, TruthEpoch* last_truth = nullptr) {
  Errors worst;
  std::unique_ptr<Strapdown> ins;
  synthesize_imu(s, rate_hz, model, 7, [&](const TruthEpoch& e, const ImuIncrement* imu) {
    if (!imu) {
      ins = std::make_unique<Strapdown>(nav_state_from_truth(e), options);
      return;
    }
    ins->update(*imu);
    const NavState& x = ins->state();
    EXPECT_EQ(x.t, e.t);
    worst.horizontal_m = std::max(worst.horizontal_m, horizontal_m(x, e));
    worst.vertical_m = std::max(worst.vertical_m, std::abs(x.height_m - e.height_m));
    worst.velocity_mps = std::max(worst.velocity_mps, (x.v_enu_mps - e.v_enu_mps).norm());
    const Eigen::Quaterniond qt = q_b_n_from_euler({e.heading_rad, e.pitch_rad, e.roll_rad});
    worst.attitude_rad = std::max(worst.attitude_rad, x.q_b_n.angularDistance(qt));
    if (last) *last = x;
    if (last_truth) *last_truth = e;
  });
  return worst;
}

// 600 s of vehicle manoeuvres: accelerations, banked turns (one of 450°), climbs, a roll.
Scenario manoeuvres_600s() {
  Scenario s;
  s.start = gps_time_from_week_tow(2300, 5000.0);
  s.initial = {deg_to_rad(34.25), deg_to_rad(108.95), 420.0, 5.0, 0.0, 0.0, deg_to_rad(45.0)};
  s.segments = {{SegmentType::Accelerate, 40.0, 20.0},
                {SegmentType::Roll, 4.0, deg_to_rad(25.0)},
                {SegmentType::Heading, 30.0, deg_to_rad(90.0)},
                {SegmentType::Roll, 4.0, deg_to_rad(-25.0)},
                {SegmentType::Pitch, 8.0, deg_to_rad(6.0)},
                {SegmentType::Accelerate, 60.0, 10.0},
                {SegmentType::Pitch, 12.0, deg_to_rad(-10.0)},
                {SegmentType::Accelerate, 40.0, 0.0},
                {SegmentType::Pitch, 6.0, deg_to_rad(4.0)},
                {SegmentType::Roll, 3.0, deg_to_rad(-30.0)},
                {SegmentType::Heading, 90.0, deg_to_rad(-450.0)},
                {SegmentType::Roll, 3.0, deg_to_rad(30.0)},
                {SegmentType::Roll, 20.0, deg_to_rad(360.0)},
                {SegmentType::Accelerate, 80.0, -25.0},
                {SegmentType::Heading, 60.0, deg_to_rad(135.0)},
                {SegmentType::Accelerate, 140.0, 15.0}};
  return s;
}

}  // namespace

// The requirement: the ideal IMU of a 600 s manoeuvring scenario at 200 Hz,
// integrated from the true initial state, stays within 0.1 m horizontally and
// 0.01 m/s of the truth. Guards the consistency of trajectory, IMU synthesis and
// mechanisation (earth rate, transport rate, gravity, Coriolis, frames).
TEST(Strapdown, IdealImuOf600sManoeuvresFollowsTheTruth) {
  const Scenario s = manoeuvres_600s();
  ASSERT_NEAR(scenario_duration_s(s), 600.0, 1e-9);
  NavState end;
  TruthEpoch truth_end;
  const Errors e = run(s, 200.0, {}, {}, &end, &truth_end);
  EXPECT_LT(e.horizontal_m, 0.1);
  EXPECT_LT(e.velocity_mps, 0.01);
  EXPECT_LT(e.vertical_m, 0.1);
  EXPECT_LT(e.attitude_rad, 1e-5);
  EXPECT_EQ(end.t, s.start + 600 * kNsPerSecond);
  // The path really went somewhere (kilometres, and a full heading history).
  EXPECT_GT(std::hypot((truth_end.lat_rad - s.initial.lat_rad) * 6.37e6,
                       (truth_end.lon_rad - s.initial.lon_rad) * 6.37e6 * std::cos(s.initial.lat_rad)),
            2000.0);
  RecordProperty("worst_horizontal_m", std::to_string(e.horizontal_m));
  RecordProperty("worst_velocity_mps", std::to_string(e.velocity_mps));
}

// Standing still for 5 minutes: gravity and earth rate cancel to the millimetre.
TEST(Strapdown, StaticIdealImuStaysPut) {
  Scenario s;
  s.initial = {deg_to_rad(-33.9), deg_to_rad(151.2), 50.0, 0.0, deg_to_rad(3.0), deg_to_rad(-2.0), deg_to_rad(250.0)};
  s.segments = {{SegmentType::Accelerate, 300.0, 0.0}};
  const Errors e = run(s, 50.0);
  EXPECT_LT(e.horizontal_m, 1e-3);
  EXPECT_LT(e.vertical_m, 1e-3);
  EXPECT_LT(e.velocity_mps, 1e-5);
  EXPECT_LT(e.attitude_rad, 1e-8);
}

// An east accelerometer bias b at rest, heading 90° (body x east), gives
// δE ≈ ½·b·t² over a time short against the Schuler period (84 min).
TEST(Strapdown, AccelerometerBiasDriftsAsHalfBTSquared) {
  Scenario s;
  s.initial = {deg_to_rad(45.0), 0.0, 0.0, 0.0, 0.0, 0.0, deg_to_rad(90.0)};
  s.segments = {{SegmentType::Accelerate, 60.0, 0.0}};
  ImuErrorModel m;
  m.accel.bias_mps2 = Eigen::Vector3d(1e-3, 0, 0);
  NavState end;
  TruthEpoch truth;
  run(s, 100.0, m, {}, &end, &truth);
  const RadiiOfCurvature r = radii_of_curvature(truth.lat_rad);
  const double east = wrap_pi(end.lon_rad - truth.lon_rad) * r.prime_vertical_m * std::cos(truth.lat_rad);
  const double expected = 0.5 * 1e-3 * 60.0 * 60.0;  // 1.8 m
  EXPECT_NEAR(east, expected, 0.02 * expected);
  EXPECT_NEAR(end.v_enu_mps.x(), 1e-3 * 60.0, 0.02 * 0.06);
}

// A gyro bias b about body x (forward, pointing east) at rest: the solution rolls
// right side down at rate b, so the body's (0, 0, g) specific force is resolved with
// a northward component −g·b·t: the north velocity error is −½·g·b·t².
TEST(Strapdown, GyroBiasRollsTheSolutionAndTurnsGravityNorth) {
  Scenario s;
  s.initial = {deg_to_rad(30.0), 0.0, 0.0, 0.0, 0.0, 0.0, deg_to_rad(90.0)};
  s.segments = {{SegmentType::Accelerate, 30.0, 0.0}};
  ImuErrorModel m;
  m.gyro.bias_radps = Eigen::Vector3d(dph_to_radps(100.0), 0, 0);
  NavState end;
  TruthEpoch truth;
  run(s, 100.0, m, {}, &end, &truth);
  const double b = dph_to_radps(100.0), t = 30.0, g = 9.7933;
  EXPECT_NEAR(end.v_enu_mps.y(), -0.5 * g * b * t * t, 0.03 * 0.5 * g * b * t * t);
  const EulerAngles a = end.euler();
  EXPECT_NEAR(wrap_pi(a.roll_rad - truth.roll_rad), b * t, 0.02 * b * t);
  EXPECT_NEAR(wrap_pi(a.pitch_rad - truth.pitch_rad), 0.0, 0.02 * b * t);
}

TEST(Strapdown, RejectsBadInput) {
  NavState bad;
  bad.lat_rad = kPi / 2;
  EXPECT_THROW(Strapdown{bad}, std::invalid_argument);
  NavState ok;
  Strapdown ins(ok);
  EXPECT_THROW(ins.update(0, 0.0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()), std::invalid_argument);
  EXPECT_THROW(ins.update(0, 0.01, Eigen::Vector3d(NAN, 0, 0), Eigen::Vector3d::Zero()), std::invalid_argument);
  const NavEpoch n = to_nav_epoch(ins.state());
  EXPECT_EQ(n.solution, NavSolution::InertialOnly);
}
