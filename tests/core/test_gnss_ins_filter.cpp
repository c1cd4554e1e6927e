// Loosely coupled GNSS/INS filter on synthetic IMU data of manoeuvring scenarios,
// aided by fixes made from the truth plus seeded noise.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/gnss_ins_filter.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/random.hpp"
#include "navcal/core/strapdown.hpp"
#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"

using namespace navcal::core;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
using Vector15d = Eigen::Matrix<double, GnssInsFilter::kStates, 1>;

// 600 s of manoeuvres: accelerations, banked turns (one of 450°), climbs and dives, a full roll.
std::vector<Segment> manoeuvres_600s() {
  return {{SegmentType::Accelerate, 40.0, 20.0},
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
}

Scenario scenario_with(std::vector<Segment> segments) {
  Scenario s;
  s.start = gps_time_from_week_tow(2300, 5000.0);
  s.initial = {deg_to_rad(34.25), deg_to_rad(108.95), 420.0, 5.0, 0.0, 0.0, deg_to_rad(45.0)};
  s.segments = std::move(segments);
  return s;
}

// The tactical-grade IMU of the brief: constant biases (different per axis), ARW, VRW.
ImuErrorModel tactical_imu() {
  ImuErrorModel m;
  m.gyro.bias_radps = Eigen::Vector3d(dph_to_radps(1.0), dph_to_radps(-0.8), dph_to_radps(1.2));
  m.gyro.arw_radpsqrts = dpsh_to_radpssqrt(0.1);
  m.accel.bias_mps2 = Eigen::Vector3d(1.0, -0.7, 0.8) * 1e-3 * kStandardGravity_mps2;
  m.accel.vrw_mpspsqrts = 0.05 / 60.0;
  return m;
}

/// Estimate − truth in the filter's error-state terms: ENU position [m], velocity,
/// attitude φ with Ĉ = (I − [φ×])·C.
struct TruthError {
  Eigen::Vector3d r_enu_m, v_enu_mps, attitude_rad;
  double horizontal_m() const { return std::hypot(r_enu_m.x(), r_enu_m.y()); }
};

TruthError error_against(const NavState& x, const TruthEpoch& e) {
  const RadiiOfCurvature r = radii_of_curvature(e.lat_rad);
  TruthError err;
  err.r_enu_m = {wrap_pi(x.lon_rad - e.lon_rad) * (r.prime_vertical_m + e.height_m) * std::cos(e.lat_rad),
                 (x.lat_rad - e.lat_rad) * (r.meridian_m + e.height_m), x.height_m - e.height_m};
  err.v_enu_mps = x.v_enu_mps - e.v_enu_mps;
  Eigen::Quaterniond dq = x.q_b_n * q_b_n_from_euler({e.heading_rad, e.pitch_rad, e.roll_rad}).conjugate();
  if (dq.w() < 0) dq.coeffs() = -dq.coeffs();
  err.attitude_rad = -2.0 * dq.vec();  // Ĉ·Cᵀ = R(−φ)
  return err;
}

struct RunSetup {
  Scenario scenario;
  double imu_rate_hz = 100.0;
  ImuErrorModel imu;
  GnssInsConfig config;
  double fix_rate_hz = 10.0;
  Eigen::Vector3d fix_sigma_enu_m = Eigen::Vector3d::Constant(0.02);
  bool fix_velocity = false;
  Eigen::Vector3d fix_sigma_v_enu_mps = Eigen::Vector3d::Constant(0.02);
  Eigen::Vector3d lever_arm_b_m = Eigen::Vector3d::Zero();  // of the simulated antenna
  double outage_from_s = kInf, outage_to_s = kInf;          // no fixes in [from, to)
  // Initial error of the filter's state (estimate − truth).
  Eigen::Vector3d initial_dr_enu_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d initial_dv_enu_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d initial_attitude_rad = Eigen::Vector3d::Zero();  // φ as in TruthError
  std::uint64_t seed = 11;
};

/// Called after every IMU epoch's predict (and the fix, if one was applied there),
/// with the time since the start.
using Observer = std::function<void(double t_s, const TruthEpoch&, const GnssInsFilter&, bool fix_applied)>;

// Runs the filter over the scenario; fixes from the truth (antenna at the lever arm) plus noise.
void run(const RunSetup& setup, const Observer& observe) {
  NormalStream noise(setup.seed);
  std::unique_ptr<GnssInsFilter> filter;
  const long fix_every = std::lround(setup.imu_rate_hz / setup.fix_rate_hz);
  long k = 0;
  synthesize_imu(setup.scenario, setup.imu_rate_hz, setup.imu, setup.seed + 1000,
                 [&](const TruthEpoch& e, const ImuIncrement* imu) {
                   if (!imu) {
                     NavState x0 = nav_state_from_truth(e);
                     const RadiiOfCurvature r = radii_of_curvature(e.lat_rad);
                     x0.lat_rad += setup.initial_dr_enu_m.y() / (r.meridian_m + e.height_m);
                     x0.lon_rad += setup.initial_dr_enu_m.x() / ((r.prime_vertical_m + e.height_m) * std::cos(e.lat_rad));
                     x0.height_m += setup.initial_dr_enu_m.z();
                     x0.v_enu_mps += setup.initial_dv_enu_mps;
                     x0.q_b_n = quaternion_from_rotation_vector(-setup.initial_attitude_rad) * x0.q_b_n;
                     filter = std::make_unique<GnssInsFilter>(x0, setup.config);
                     return;
                   }
                   filter->predict(*imu);
                   ++k;
                   const double t_s = seconds_between(setup.scenario.start, e.t);
                   bool fixed = false;
                   if (k % fix_every == 0 && !(t_s >= setup.outage_from_s && t_s < setup.outage_to_s)) {
                     const RadiiOfCurvature r = radii_of_curvature(e.lat_rad);
                     const double Rm = r.meridian_m + e.height_m, Rn = r.prime_vertical_m + e.height_m;
                     const Eigen::Matrix3d C = C_b_n_from_euler({e.heading_rad, e.pitch_rad, e.roll_rad});
                     const Eigen::Vector3d l_n = C * setup.lever_arm_b_m;
                     Eigen::Vector3d d = l_n;
                     for (int i = 0; i < 3; ++i) d(i) += setup.fix_sigma_enu_m(i) * noise();
                     GnssFix fix;
                     fix.t = e.t;
                     fix.lat_rad = e.lat_rad + d.y() / Rm;
                     fix.lon_rad = e.lon_rad + d.x() / (Rn * std::cos(e.lat_rad));
                     fix.height_m = e.height_m + d.z();
                     fix.sigma_enu_m = setup.fix_sigma_enu_m;
                     fix.solution = NavSolution::RtkFixed;
                     if (setup.fix_velocity) {
                       const Eigen::Vector3d w_in =
                           earth_rate_enu_radps(e.lat_rad) + omega_en_n_radps(e.lat_rad, e.height_m, e.v_enu_mps);
                       fix.has_velocity = true;
                       fix.v_enu_mps = e.v_enu_mps + C * e.omega_ib_b_radps.cross(setup.lever_arm_b_m) - w_in.cross(l_n);
                       for (int i = 0; i < 3; ++i) fix.v_enu_mps(i) += setup.fix_sigma_v_enu_mps(i) * noise();
                       fix.sigma_v_enu_mps = setup.fix_sigma_v_enu_mps;
                     }
                     filter->update(fix);
                     fixed = true;
                   }
                   observe(t_s, e, *filter, fixed);
                 });
}

/// Normalised estimation error squared of position and velocity (6 degrees of freedom).
double nees_position_velocity(const TruthError& err, const GnssInsFilter::Covariance& P) {
  Eigen::Matrix<double, 6, 1> e;
  e << err.r_enu_m, err.v_enu_mps;
  const Eigen::Matrix<double, 6, 6> Ppv = P.topLeftCorner<6, 6>();
  return e.dot(Ppv.ldlt().solve(e));
}

std::string sci(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", x);
  return buf;
}

template <class F>
void expect_invalid_argument_naming(F&& f, const std::string& field) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected std::invalid_argument naming " << field;
  } catch (const std::invalid_argument& ex) {
    EXPECT_NE(std::string(ex.what()).find(field), std::string::npos) << "message: " << ex.what();
  }
}

}  // namespace

// Ideal IMU, 10 Hz fixes with 2 cm noise, starting 0.5 m / 5 cm/s / 1–3 mrad off:
// after 20 s the filter stays within a few centimetres of the truth, and its
// covariance is consistent with the actual error (mean 6-dof NEES of position and
// velocity near its expectation 6; a filter whose P were 10× too small or too large
// would give ≈ 60 or ≈ 0.6). The filter is given a small noise floor (0.001 °/√h,
// 0.001 m/s/√h) for the mechanisation's own algorithmic error during 18 °/s rolls at
// 100 Hz: with none its P shrinks below those millimetre-level errors (NEES ≈ 200).
TEST(GnssInsFilter, IdealImuFollowsTheTruthWithConsistentCovariance) {
  RunSetup setup;
  setup.scenario = scenario_with(manoeuvres_600s());
  setup.initial_dr_enu_m = {0.5, -0.4, 0.3};
  setup.initial_dv_enu_mps = {0.05, 0.03, -0.02};
  setup.initial_attitude_rad = {1e-3, -1e-3, 3e-3};
  setup.config.initial_sigma.position_enu_m.setConstant(1.0);
  setup.config.initial_sigma.velocity_enu_mps.setConstant(0.1);
  setup.config.initial_sigma.attitude_rad = {2e-3, 2e-3, 5e-3};
  setup.config.initial_sigma.gyro_bias_radps.setConstant(dph_to_radps(1.0));
  setup.config.initial_sigma.accel_bias_mps2.setConstant(1e-3);
  setup.config.noise.gyro_arw_radpsqrts = dpsh_to_radpssqrt(0.001);
  setup.config.noise.accel_vrw_mpspsqrts = 0.001 / 60.0;
  double worst_horizontal_m = 0, worst_vertical_m = 0, nees_sum = 0;
  long nees_n = 0;
  run(setup, [&](double t_s, const TruthEpoch& e, const GnssInsFilter& f, bool fixed) {
    EXPECT_EQ(f.state().t, e.t);
    if (t_s < 20.0) return;
    const TruthError err = error_against(f.state(), e);
    worst_horizontal_m = std::max(worst_horizontal_m, err.horizontal_m());
    worst_vertical_m = std::max(worst_vertical_m, std::abs(err.r_enu_m.z()));
    if (fixed) {
      nees_sum += nees_position_velocity(err, f.covariance());
      ++nees_n;
    }
  });
  const double mean_nees = nees_sum / static_cast<double>(nees_n);
  EXPECT_LT(worst_horizontal_m, 0.04);
  EXPECT_LT(worst_vertical_m, 0.04);
  EXPECT_GT(nees_n, 5000);
  EXPECT_GT(mean_nees, 2.0);
  EXPECT_LT(mean_nees, 12.0);
  RecordProperty("worst_horizontal_m", std::to_string(worst_horizontal_m));
  RecordProperty("worst_vertical_m", std::to_string(worst_vertical_m));
  RecordProperty("mean_nees_6dof", std::to_string(mean_nees));
}

// With the antenna 1.5 m from the IMU the filter, told the lever arm, still tracks
// the IMU (not the antenna) to centimetres through the manoeuvres; told nothing, it is
// off by about the lever arm.
TEST(GnssInsFilter, LeverArmIsCompensated) {
  RunSetup setup;
  setup.scenario = scenario_with(manoeuvres_600s());
  setup.lever_arm_b_m = {0.8, -0.3, 1.2};
  setup.fix_velocity = true;
  setup.config.initial_sigma.position_enu_m.setConstant(2.0);
  setup.config.initial_sigma.attitude_rad = {2e-3, 2e-3, 5e-3};
  for (const bool told : {true, false}) {
    setup.config.lever_arm_b_m = told ? setup.lever_arm_b_m : Eigen::Vector3d::Zero();
    double worst_m = 0, mean_m = 0;
    long n = 0;
    run(setup, [&](double t_s, const TruthEpoch& e, const GnssInsFilter& f, bool) {
      if (t_s < 20.0) return;
      const double d = error_against(f.state(), e).r_enu_m.norm();
      worst_m = std::max(worst_m, d);
      mean_m += d;
      ++n;
    });
    mean_m /= static_cast<double>(n);
    if (told) {
      EXPECT_LT(worst_m, 0.05);
      RecordProperty("worst_position_error_with_lever_arm_m", std::to_string(worst_m));
    } else {
      EXPECT_GT(mean_m, 0.5);
    }
  }
}

// Tactical-grade IMU, 600 s of manoeuvres with 10 Hz position and velocity fixes,
// then a 60 s outage (a turn and an acceleration), then fixes again for 60 s.
TEST(GnssInsFilter, TacticalImuBiasesConvergeAndOutageDriftStaysWithinTheCovariance) {
  std::vector<Segment> segments = manoeuvres_600s();
  segments.push_back({SegmentType::Heading, 30.0, deg_to_rad(60.0)});
  segments.push_back({SegmentType::Accelerate, 30.0, 5.0});
  segments.push_back({SegmentType::Accelerate, 60.0, 0.0});
  RunSetup setup;
  setup.scenario = scenario_with(segments);
  setup.imu = tactical_imu();
  setup.imu_rate_hz = 100.0;
  setup.config.noise = gnss_ins_noise_from(setup.imu, setup.imu_rate_hz);
  setup.config.initial_sigma.position_enu_m.setConstant(2.0);
  setup.config.initial_sigma.velocity_enu_mps.setConstant(0.2);
  setup.config.initial_sigma.attitude_rad = {2e-3, 2e-3, 1e-2};
  setup.config.initial_sigma.gyro_bias_radps.setConstant(dph_to_radps(5.0));
  setup.config.initial_sigma.accel_bias_mps2.setConstant(3e-3 * kStandardGravity_mps2);
  setup.initial_dr_enu_m = {1.0, -1.0, 0.5};
  setup.initial_dv_enu_mps = {0.1, -0.1, 0.05};
  setup.initial_attitude_rad = {1e-3, -1e-3, 5e-3};
  setup.fix_sigma_enu_m = {0.05, 0.05, 0.1};
  setup.fix_velocity = true;
  setup.fix_sigma_v_enu_mps.setConstant(0.02);
  setup.outage_from_s = 600.0;
  setup.outage_to_s = 660.0;

  Eigen::Vector3d gyro_err_radps = Eigen::Vector3d::Constant(kInf), accel_err_mps2 = gyro_err_radps;
  Eigen::Vector3d gyro_sigma_radps = gyro_err_radps, accel_sigma_mps2 = gyro_err_radps;
  double drift_m = -1, drift_sigma_m = -1;
  bool aided_before = true, inertial_during = true, aided_after = true;
  NavSolution solution_during = NavSolution::Unknown, solution_after = NavSolution::Unknown;
  run(setup, [&](double t_s, const TruthEpoch& e, const GnssInsFilter& f, bool fixed) {
    if (t_s > 1.0 && t_s < 600.0) aided_before = aided_before && f.status() == GnssInsStatus::Aided;
    if (std::abs(t_s - 599.99) < 1e-6) {  // the last epoch before the outage
      const GnssInsFilter::Covariance P = f.covariance();
      gyro_err_radps = f.gyro_bias_radps() - setup.imu.gyro.bias_radps;
      accel_err_mps2 = f.accel_bias_mps2() - setup.imu.accel.bias_mps2;
      gyro_sigma_radps = P.diagonal().segment<3>(GnssInsFilter::kGyroBias).cwiseSqrt();
      accel_sigma_mps2 = P.diagonal().segment<3>(GnssInsFilter::kAccelBias).cwiseSqrt();
    }
    if (t_s > 601.5 && t_s < 660.0) {
      inertial_during = inertial_during && f.status() == GnssInsStatus::InertialOnly;
      solution_during = f.nav_epoch().solution;
    }
    if (std::abs(t_s - 659.99) < 1e-6) {  // the end of the outage, before the first fix
      drift_m = error_against(f.state(), e).horizontal_m();
      const GnssInsFilter::Covariance P = f.covariance();
      drift_sigma_m = std::sqrt(P(0, 0) + P(1, 1));
    }
    if (t_s >= 660.0 && fixed) {
      aided_after = aided_after && f.status() == GnssInsStatus::Aided;
      solution_after = f.nav_epoch().solution;
    }
  });

  // Bias convergence from an initial estimate of zero (error = the whole bias). What
  // 600 s can give is limited by the noise: with ARW N = 0.1 °/√h a gyro bias is known
  // at best to ≈ N/√T = 0.24 °/h (the filter's own 1σ is 0.26–0.27 °/h on x, y; the
  // vertical gyro only through heading, 0.55 °/h). Accelerometer biases separate from
  // tilt through the turns (1σ 0.04 mg forward, 0.02 mg left, 0.004 mg up). Tolerance:
  // within 3σ of the filter's covariance, and the error below half the true gyro bias
  // and below 0.15 mg (15 % of the accelerometer bias, ≈ 3.5σ on the worst axis).
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(gyro_err_radps(i)), 3.0 * gyro_sigma_radps(i)) << "gyro axis " << i;
    EXPECT_LT(std::abs(accel_err_mps2(i)), 3.0 * accel_sigma_mps2(i)) << "accel axis " << i;
    EXPECT_LT(std::abs(gyro_err_radps(i)), 0.5 * std::abs(setup.imu.gyro.bias_radps(i))) << "gyro axis " << i;
    EXPECT_LT(std::abs(accel_err_mps2(i)), 0.15e-3 * kStandardGravity_mps2) << "accel axis " << i;
  }
  // 60 s without GNSS: metres (the ARW alone, tilt random walk integrated twice,
  // gives ≈ g·N·t^2.5/√20 ≈ 1.8 m per axis), and within 3σ of the filter's
  // predicted horizontal spread. tests/drivers/test_virtual_terminal_nav.cpp
  // checks the drift's distribution over seeds against the covariance.
  EXPECT_GT(drift_m, 0.1);
  EXPECT_LT(drift_m, 5.0);
  EXPECT_LT(drift_m, 3.0 * drift_sigma_m);
  EXPECT_TRUE(aided_before);
  EXPECT_TRUE(inertial_during);
  EXPECT_EQ(solution_during, NavSolution::InertialOnly);
  EXPECT_TRUE(aided_after);
  EXPECT_EQ(solution_after, NavSolution::RtkFixed);
  RecordProperty("outage_60s_horizontal_drift_m", std::to_string(drift_m));
  RecordProperty("outage_60s_predicted_horizontal_sigma_m", std::to_string(drift_sigma_m));
  for (int i = 0; i < 3; ++i) {
    const std::string axis = std::string(1, "xyz"[i]);
    RecordProperty("gyro_bias_error_dph_" + axis, std::to_string(radps_to_dph(gyro_err_radps(i))));
    RecordProperty("gyro_bias_sigma_dph_" + axis, std::to_string(radps_to_dph(gyro_sigma_radps(i))));
    RecordProperty("accel_bias_error_mg_" + axis, std::to_string(accel_err_mps2(i) / kStandardGravity_mps2 * 1e3));
    RecordProperty("accel_bias_sigma_mg_" + axis, std::to_string(accel_sigma_mps2(i) / kStandardGravity_mps2 * 1e3));
  }
}

// One hour at 20 Hz with 1 Hz fixes and the full stochastic IMU model (Gauss–Markov
// and random-walk biases, per-sample noise): after every update P is exactly
// symmetric and positive definite (smallest eigenvalue > 0, Cholesky succeeds),
// also normalised to unit diagonal, and no variance grows without bound.
TEST(GnssInsFilter, JosephUpdateKeepsCovarianceSymmetricPositiveDefinite) {
  std::vector<Segment> segments;
  for (int i = 0; i < 6; ++i) {
    for (const Segment& s : manoeuvres_600s()) segments.push_back(s);
    segments.back().change = i % 2 == 0 ? 0.0 : -10.0;  // keep the speed within 5…40 m/s
  }
  RunSetup setup;
  setup.scenario = scenario_with(segments);
  setup.imu_rate_hz = 20.0;
  setup.fix_rate_hz = 1.0;
  setup.imu = tactical_imu();
  setup.imu.gyro_noise.bias_instability_sigma = dph_to_radps(0.1);
  setup.imu.gyro_noise.bias_instability_tau_s = 300.0;
  setup.imu.gyro_noise.random_walk = dph_to_radps(0.01) / 60.0;
  setup.imu.accel_noise.bias_instability_sigma = 5e-5;
  setup.imu.accel_noise.bias_instability_tau_s = 300.0;
  setup.imu.accel_noise.bias_white_sigma = 1e-5;
  setup.config.noise = gnss_ins_noise_from(setup.imu, setup.imu_rate_hz);
  setup.fix_sigma_enu_m = {0.5, 0.5, 1.0};
  setup.fix_velocity = true;
  setup.fix_sigma_v_enu_mps.setConstant(0.05);
  setup.config.lever_arm_b_m = setup.lever_arm_b_m = {0.5, 0.2, 0.9};
  ASSERT_NEAR(scenario_duration_s(setup.scenario), 3600.0, 1e-9);
  long checked = 0;
  double worst_asymmetry = 0, smallest_eigenvalue = kInf, smallest_normalised = kInf;
  Vector15d largest_variance = Vector15d::Zero();
  run(setup, [&](double t_s, const TruthEpoch&, const GnssInsFilter& f, bool fixed) {
    if (!fixed) return;
    const GnssInsFilter::Covariance P = f.covariance();
    worst_asymmetry = std::max(worst_asymmetry, (P - P.transpose()).cwiseAbs().maxCoeff());
    const Eigen::SelfAdjointEigenSolver<GnssInsFilter::Covariance> eig(P, Eigen::EigenvaluesOnly);
    smallest_eigenvalue = std::min(smallest_eigenvalue, eig.eigenvalues().minCoeff());
    const Vector15d inv_sd = P.diagonal().cwiseSqrt().cwiseInverse();
    const GnssInsFilter::Covariance R = inv_sd.asDiagonal() * P * inv_sd.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<GnssInsFilter::Covariance> eig_r(R, Eigen::EigenvaluesOnly);
    smallest_normalised = std::min(smallest_normalised, eig_r.eigenvalues().minCoeff());
    EXPECT_EQ(Eigen::LLT<GnssInsFilter::Covariance>(P).info(), Eigen::Success) << "t = " << t_s;
    if (t_s > 600.0) largest_variance = largest_variance.cwiseMax(P.diagonal());
    ++checked;
  });
  EXPECT_GT(checked, 3500);
  EXPECT_EQ(worst_asymmetry, 0.0);
  EXPECT_GT(smallest_eigenvalue, 0.0);
  EXPECT_GT(smallest_normalised, 0.0);
  // Bounded: after the first 10 min position stays below (1 m)², attitude below (3 mrad)².
  EXPECT_LT(largest_variance.segment<3>(GnssInsFilter::kPosition).maxCoeff(), 1.0);
  EXPECT_LT(largest_variance.segment<3>(GnssInsFilter::kAttitude).maxCoeff(), 9e-6);
  RecordProperty("smallest_eigenvalue", sci(smallest_eigenvalue));
  RecordProperty("smallest_normalised_eigenvalue", sci(smallest_normalised));
  RecordProperty("largest_attitude_sigma_rad", sci(std::sqrt(largest_variance.segment<3>(GnssInsFilter::kAttitude).maxCoeff())));
}

// The variances a terminal reports with every output epoch are the diagonal
// of the full covariance, at every IMU epoch: between covariance steps (a
// pending part propagated), just after one, and after a fix; with and without
// Gauss-Markov bias terms (the F_ii of the noise term).
TEST(GnssInsFilter, CovarianceDiagonalIsTheDiagonalOfTheCovariance) {
  for (const double tau_s : {0.0, 300.0}) {
    RunSetup setup;
    setup.scenario = scenario_with(manoeuvres_600s());
    setup.imu_rate_hz = 200.0;
    setup.fix_rate_hz = 10.0;
    setup.imu = tactical_imu();
    setup.config.noise = gnss_ins_noise_from(setup.imu, setup.imu_rate_hz);
    setup.config.noise.gyro_bias_tau_s = setup.config.noise.accel_bias_tau_s = tau_s;
    setup.config.covariance_step_s = 0.05;  // 10 epochs: most epochs have a pending part
    setup.fix_velocity = true;
    setup.fix_sigma_v_enu_mps.setConstant(0.05);
    long checked = 0;
    double worst = 0;
    run(setup, [&](double, const TruthEpoch&, const GnssInsFilter& f, bool) {
      const Vector15d full = f.covariance().diagonal();
      const Vector15d d = f.covariance_diagonal();
      for (int i = 0; i < GnssInsFilter::kStates; ++i) {
        ASSERT_GT(full(i), 0.0);
        worst = std::max(worst, std::abs(d(i) - full(i)) / full(i));
      }
      ++checked;
    });
    EXPECT_GT(checked, 100000) << "tau " << tau_s;
    EXPECT_LT(worst, 1e-12) << "tau " << tau_s << ": relative difference";
  }
}

// Before any fix the solution is inertial-only; a fix makes it aided with the fix's
// solution type; it falls back after aided_timeout_s without fixes.
TEST(GnssInsFilter, StatusFollowsTheLastFix) {
  NavState x0;
  x0.lat_rad = deg_to_rad(45.0);
  x0.t = 1'000'000'000'000;
  GnssInsConfig c;
  c.aided_timeout_s = 0.5;
  GnssInsFilter f(x0, c);
  EXPECT_EQ(f.status(), GnssInsStatus::InertialOnly);
  EXPECT_EQ(f.nav_epoch().solution, NavSolution::InertialOnly);
  EXPECT_EQ(f.seconds_since_fix(), kInf);
  const double g = normal_gravity_mps2(x0.lat_rad, 0.0);
  const Eigen::Vector3d dv(0, 0, g * 0.01);
  GpsTimeNs t = x0.t;
  auto step = [&] {
    t += 10'000'000;
    f.predict(t, 0.01, earth_rate_enu_radps(x0.lat_rad) * 0.01, dv);
  };
  step();
  GnssFix fix;
  fix.t = t;
  fix.lat_rad = x0.lat_rad;
  fix.sigma_enu_m.setConstant(0.5);
  fix.solution = NavSolution::Dgnss;
  const GnssUpdateResult r = f.update(fix);
  EXPECT_EQ(r.dimension, 3);
  EXPECT_GE(r.nis, 0.0);
  EXPECT_EQ(f.status(), GnssInsStatus::Aided);
  EXPECT_EQ(f.nav_epoch().solution, NavSolution::Dgnss);
  for (int i = 0; i < 50; ++i) step();
  EXPECT_EQ(f.status(), GnssInsStatus::Aided);  // 0.50 s
  step();
  EXPECT_EQ(f.status(), GnssInsStatus::InertialOnly);
  EXPECT_EQ(f.nav_epoch().solution, NavSolution::InertialOnly);
  EXPECT_NEAR(f.seconds_since_fix(), 0.51, 1e-9);
}

// A height measurement is a scalar Kalman update of the vertical position: with
// a prior 1σ of 5 m and a measurement 2 m below with 1σ 1 m the height moves by
// 2·25/26 m and its variance becomes 25/26 m²; it is not a fix (the status and
// the time since the last fix do not change); bad values are refused by name.
TEST(GnssInsFilter, HeightMeasurementIsAScalarUpdateAndNotAFix) {
  NavState x0;
  x0.lat_rad = deg_to_rad(40.0);
  x0.height_m = 100.0;
  x0.t = 1'000'000'000'000;
  GnssInsConfig c;
  c.initial_sigma.position_enu_m = {1.0, 1.0, 5.0};
  GnssInsFilter f(x0, c);
  const GnssUpdateResult r = f.update_height(98.0, 1.0);
  EXPECT_EQ(r.dimension, 1);
  EXPECT_DOUBLE_EQ(r.position_innovation_enu_m.z(), 2.0);
  EXPECT_NEAR(r.nis, 4.0 / 26.0, 1e-12);
  EXPECT_NEAR(f.state().height_m, 100.0 - 2.0 * 25.0 / 26.0, 1e-9);
  const GnssInsFilter::Covariance P = f.covariance();
  EXPECT_NEAR(P(GnssInsFilter::kPosition + 2, GnssInsFilter::kPosition + 2), 25.0 / 26.0, 1e-12);
  EXPECT_NEAR(P(GnssInsFilter::kPosition, GnssInsFilter::kPosition), 1.0, 1e-12) << "east untouched";
  EXPECT_NEAR(f.state().lat_rad, x0.lat_rad, 1e-15);
  EXPECT_EQ(f.status(), GnssInsStatus::InertialOnly);
  EXPECT_EQ(f.seconds_since_fix(), kInf);
  expect_invalid_argument_naming([&] { f.update_height(NAN, 1.0); }, "height measurement");
  expect_invalid_argument_naming([&] { f.update_height(100.0, 0.0); }, "height sigma_m");
  expect_invalid_argument_naming([&] { f.update_height(100.0, INFINITY); }, "height sigma_m");
}

TEST(GnssInsFilter, RejectsBadInputNamingTheField) {
  NavState x0;
  x0.lat_rad = deg_to_rad(30.0);
  {
    GnssInsConfig c;
    c.initial_sigma.position_enu_m.x() = -1.0;
    expect_invalid_argument_naming([&] { GnssInsFilter f(x0, c); }, "initial_sigma.position_enu_m");
    c = {};
    c.initial_sigma.attitude_rad.z() = 0.0;
    expect_invalid_argument_naming([&] { GnssInsFilter f(x0, c); }, "initial_sigma.attitude_rad");
    c = {};
    c.noise.gyro_arw_radpsqrts = -1e-6;
    expect_invalid_argument_naming([&] { GnssInsFilter f(x0, c); }, "noise.gyro_arw_radpsqrts");
    c = {};
    c.noise.accel_bias_tau_s = NAN;
    expect_invalid_argument_naming([&] { GnssInsFilter f(x0, c); }, "noise.accel_bias_tau_s");
    c = {};
    c.covariance_step_s = 0.0;
    expect_invalid_argument_naming([&] { GnssInsFilter f(x0, c); }, "covariance_step_s");
    c = {};
    c.lever_arm_b_m.y() = INFINITY;
    expect_invalid_argument_naming([&] { GnssInsFilter f(x0, c); }, "lever_arm_b_m");
    NavState pole = x0;
    pole.lat_rad = kPi / 2;
    EXPECT_THROW(GnssInsFilter(pole, GnssInsConfig{}), std::invalid_argument);
  }
  GnssInsFilter f(x0, GnssInsConfig{});
  const Eigen::Vector3d z = Eigen::Vector3d::Zero();
  expect_invalid_argument_naming([&] { f.predict(10, 0.0, z, z); }, "dt_s");
  expect_invalid_argument_naming([&] { f.predict(10, -0.01, z, z); }, "dt_s");
  expect_invalid_argument_naming([&] { f.predict(10, NAN, z, z); }, "dt_s");
  expect_invalid_argument_naming([&] { f.predict(10, 0.01, Eigen::Vector3d(NAN, 0, 0), z); }, "dtheta_rad");
  expect_invalid_argument_naming([&] { f.predict(10, 0.01, z, Eigen::Vector3d(0, INFINITY, 0)); }, "dv_mps");

  GnssFix good;
  good.t = x0.t;
  good.lat_rad = x0.lat_rad;
  auto bad_fix = [&](auto&& change, const std::string& field) {
    GnssFix fix = good;
    change(fix);
    expect_invalid_argument_naming([&] { f.update(fix); }, field);
  };
  bad_fix([](GnssFix& x) { x.lat_rad = NAN; }, "fix.lat_rad");
  bad_fix([](GnssFix& x) { x.lat_rad = deg_to_rad(91.0); }, "fix.lat_rad");
  bad_fix([](GnssFix& x) { x.lon_rad = INFINITY; }, "fix.lon_rad");
  bad_fix([](GnssFix& x) { x.height_m = NAN; }, "fix.height_m");
  bad_fix([](GnssFix& x) { x.sigma_enu_m.y() = -0.1; }, "fix.sigma_enu_m");
  bad_fix([](GnssFix& x) { x.sigma_enu_m.z() = 0.0; }, "fix.sigma_enu_m");
  bad_fix(
      [](GnssFix& x) {
        x.has_velocity = true;
        x.v_enu_mps.x() = NAN;
      },
      "fix.v_enu_mps");
  bad_fix(
      [](GnssFix& x) {
        x.has_velocity = true;
        x.sigma_v_enu_mps.x() = -1.0;
      },
      "fix.sigma_v_enu_mps");
  bad_fix([](GnssFix& x) { x.t += kNsPerSecond; }, "fix.t");
  // A rejected fix changes nothing; a good one is accepted.
  EXPECT_EQ(f.status(), GnssInsStatus::InertialOnly);
  EXPECT_NO_THROW(f.update(good));
  EXPECT_EQ(f.status(), GnssInsStatus::Aided);

  ImuErrorModel m;
  expect_invalid_argument_naming([&] { gnss_ins_noise_from(m, 0.0); }, "imu_rate_hz");
}
