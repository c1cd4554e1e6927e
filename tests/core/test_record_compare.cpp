// Record comparison (§7.2.5 f, formulas (1)–(9)) on synthetic records with
// known biases, time shifts, lever arms, gaps and outages.
#include <gtest/gtest.h>

#include <GeographicLib/LocalCartesian.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/record_compare.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr GpsTimeNs kT0 = 1'400'000'000LL * kNsPerSecond;  // some GPST
const EnuOrigin kOrigin{deg_to_rad(30.5), deg_to_rad(114.3), 20.0};

/// A smooth test trajectory in the ENU frame at kOrigin: a circle of 200 m at
/// 10 m/s with a gentle climb, heading along the track, small pitch and roll.
struct State {
  Eigen::Vector3d p, v;
  double heading, pitch, roll;
};
State trajectory(double t) {
  const double R = 200.0, w = 0.05;
  State s;
  s.p = {R * std::sin(w * t), R * (1.0 - std::cos(w * t)), 2.0 * std::sin(0.02 * t)};
  s.v = {R * w * std::cos(w * t), R * w * std::sin(w * t), 0.04 * std::cos(0.02 * t)};
  s.heading = std::fmod(std::atan2(s.v.x(), s.v.y()) + 2 * std::numbers::pi, 2 * std::numbers::pi);
  s.pitch = 0.05 * std::sin(0.1 * t);
  s.roll = 0.08 * std::cos(0.07 * t);
  return s;
}

NavEpoch make_epoch(GpsTimeNs t, const State& s, const GeographicLib::LocalCartesian& lc) {
  NavEpoch e;
  e.t = t;
  double lat, lon, h;
  lc.Reverse(s.p.x(), s.p.y(), s.p.z(), lat, lon, h);
  e.lat_rad = deg_to_rad(lat);
  e.lon_rad = deg_to_rad(lon);
  e.height_m = h;
  e.v_enu_mps = s.v;
  e.heading_rad = s.heading;
  e.pitch_rad = s.pitch;
  e.roll_rad = s.roll;
  e.solution = NavSolution::RtkFixed;
  return e;
}

/// `truth` displaced by d_enu in the local-level ENU frame at the truth's own
/// position (GeographicLib::LocalCartesian there, independent of the code under test).
NavEpoch displaced_local(NavEpoch truth, const Eigen::Vector3d& d_enu) {
  const GeographicLib::LocalCartesian here(rad_to_deg(truth.lat_rad), rad_to_deg(truth.lon_rad), truth.height_m);
  double lat, lon, h;
  here.Reverse(d_enu.x(), d_enu.y(), d_enu.z(), lat, lon, h);
  truth.lat_rad = deg_to_rad(lat);
  truth.lon_rad = deg_to_rad(lon);
  truth.height_m = h;
  return truth;
}

GeographicLib::LocalCartesian local_cartesian() {
  return GeographicLib::LocalCartesian(rad_to_deg(kOrigin.lat_rad), rad_to_deg(kOrigin.lon_rad), kOrigin.height_m);
}

/// Truth at `rate_hz` over [0, duration_s].
std::vector<NavEpoch> reference_record(double duration_s, double rate_hz = 200.0) {
  const auto lc = local_cartesian();
  std::vector<NavEpoch> r;
  const auto n = static_cast<std::size_t>(duration_s * rate_hz);
  const auto step = static_cast<GpsTimeNs>(std::llround(1e9 / rate_hz));
  for (std::size_t k = 0; k <= n; ++k) {
    const GpsTimeNs t = kT0 + static_cast<GpsTimeNs>(k) * step;
    r.push_back(make_epoch(t, trajectory(seconds_between(kT0, t)), lc));
  }
  return r;
}

struct TerminalErrors {
  Eigen::Vector3d dp = Eigen::Vector3d::Zero();
  Eigen::Vector3d dv = Eigen::Vector3d::Zero();
  Eigen::Vector3d datt = Eigen::Vector3d::Zero();  // heading, pitch, roll
  double shift_s = 0.0;  ///< terminal reports the state of t + shift at tag t
};

/// Terminal at `rate_hz` over [start_s, end_s], tags offset by 2.5 ms from the
/// truth's so that every epoch is interpolated; err.dp in the local level of the
/// true position (the frame the errors are taken in).
std::vector<NavEpoch> terminal_record(double start_s, double end_s, double rate_hz, const TerminalErrors& err) {
  const auto lc = local_cartesian();
  std::vector<NavEpoch> r;
  for (double t = start_s; t <= end_s + 1e-9; t += 1.0 / rate_hz) {
    State s = trajectory(t + err.shift_s);
    s.v += err.dv;
    s.heading += err.datt.x();
    s.pitch += err.datt.y();
    s.roll += err.datt.z();
    r.push_back(displaced_local(make_epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), s, lc), err.dp));
  }
  return r;
}

// Guards: the fast ENU projection agrees with GeographicLib::LocalCartesian for
// points near and far (re-anchoring), sequential or not.
TEST(LocalEnuProjection, MatchesLocalCartesian) {
  const LocalEnuProjection proj(kOrigin);
  const auto lc = local_cartesian();
  LocalEnuProjection::Anchor anchor;
  double worst = 0.0;
  for (int k = 0; k < 4000; ++k) {
    // a path wandering up to ≈ 300 km away, at heights −100 … 9000 m
    const double lat = 30.5 + 2.5 * std::sin(k * 0.0013) + 1e-7 * k;
    const double lon = 114.3 + 3.0 * std::sin(k * 0.0009);
    const double h = 4450.0 + 4550.0 * std::sin(k * 0.01);
    double x, y, z;
    lc.Forward(lat, lon, h, x, y, z);
    const Eigen::Vector3d a = proj.forward(deg_to_rad(lat), deg_to_rad(lon), h, anchor);
    const Eigen::Vector3d b = proj.forward(deg_to_rad(lat), deg_to_rad(lon), h);
    worst = std::max(worst, (a - Eigen::Vector3d(x, y, z)).norm());
    worst = std::max(worst, (b - Eigen::Vector3d(x, y, z)).norm());
  }
  EXPECT_LT(worst, 1e-8);
  EXPECT_THROW(LocalEnuProjection(EnuOrigin{2.0, 0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(LocalEnuProjection(EnuOrigin{kNaN, 0.0, 0.0}), std::invalid_argument);
}

// Guards: constant position/velocity/attitude offsets come back as the mean
// errors, and formulas (1), (4), (7) and the horizontal/vertical split follow.
TEST(RecordCompare, KnownBiases) {
  const auto ref = reference_record(120.0);
  TerminalErrors err;
  err.dp = {1.0, -2.0, 0.5};
  err.dv = {0.1, 0.0, -0.05};
  err.datt = {deg_to_rad(0.1), deg_to_rad(-0.05), deg_to_rad(0.02)};
  const auto term = terminal_record(1.0025, 119.0025, 200.0, err);
  NavCompareOptions o;
  o.origin = kOrigin;
  const NavRunResult r = compare_run(term, ref, o);
  EXPECT_EQ(r.epochs, term.size());
  ASSERT_TRUE(r.has_position && r.has_velocity && r.has_attitude);
  EXPECT_NEAR(r.position.east.mean, 1.0, 1e-5);
  EXPECT_NEAR(r.position.north.mean, -2.0, 1e-5);
  EXPECT_NEAR(r.position.up.mean, 0.5, 1e-5);
  EXPECT_LT(r.position.east.std, 1e-5);
  EXPECT_NEAR(r.position.deviation_m, err.dp.norm(), 1e-5);
  EXPECT_NEAR(r.position.horizontal_rms_m, std::hypot(1.0, 2.0), 1e-5);
  EXPECT_NEAR(r.position.vertical_rms_m, 0.5, 1e-5);
  EXPECT_NEAR(r.position.cep50_m, std::hypot(1.0, 2.0), 1e-5);
  EXPECT_NEAR(r.position.r95_m, std::hypot(1.0, 2.0), 1e-5);
  EXPECT_NEAR(r.velocity.east.mean, 0.1, 1e-4);
  EXPECT_NEAR(r.velocity.up.mean, -0.05, 1e-4);
  EXPECT_NEAR(r.velocity.deviation_mps, err.dv.norm(), 1e-4);
  EXPECT_TRUE(r.velocity.literal_flagged);
  EXPECT_NEAR(r.velocity.deviation_literal, r.velocity.deviation_mps * std::sqrt(double(r.epochs)), 1e-9);
  EXPECT_NEAR(r.attitude.heading.mean, err.datt.x(), 1e-7);
  EXPECT_NEAR(r.attitude.pitch.mean, err.datt.y(), 1e-7);
  EXPECT_NEAR(r.attitude.roll.mean, err.datt.z(), 1e-7);
  EXPECT_NEAR(r.attitude.deviation_rad, err.datt.norm(), 1e-7);
  // A bias is not a time offset: the estimate stays near zero.
  ASSERT_TRUE(r.time_offset.observable);
  EXPECT_NEAR(r.time_offset.offset_s, 0.0, 1e-5);
}

// Guards: the time offset between the records is estimated with the right
// sign, and feeding it back aligns the records.
TEST(RecordCompare, EstimatesTimeOffset) {
  const auto ref = reference_record(120.0);
  TerminalErrors err;
  err.shift_s = 0.020;
  err.dp = {0.3, 0.2, -0.1};  // a bias as well: must not leak into the offset
  const auto term = terminal_record(2.0025, 118.0025, 100.0, err);
  const NavRunResult r = compare_run(term, ref);
  ASSERT_TRUE(r.time_offset.observable);
  EXPECT_NEAR(r.time_offset.offset_s, 0.020, 2e-4);
  EXPECT_GT(r.position.horizontal_std_m, 0.05);  // the shift shows as a rotating error
  NavCompareOptions o;
  o.terminal_time_offset_s = r.time_offset.offset_s;
  const NavRunResult fixed = compare_run(term, ref, o);
  EXPECT_LT(fixed.position.horizontal_std_m, 0.01);
  EXPECT_NEAR(fixed.position.east.mean, 0.3, 0.01);
  EXPECT_LT(fixed.velocity.deviation_mps, 0.01);
  EXPECT_NEAR(fixed.time_offset.offset_s, 0.0, 2e-4);
}

// Guards: the streaming comparison (compare_run) and the statistics of the
// stored aligned record (evaluate_run) are the same numbers.
TEST(RecordCompare, StreamingAndStoredPathsAgree) {
  const auto ref = reference_record(60.0);
  TerminalErrors err;
  err.shift_s = 0.01;
  err.dp = {0.4, -0.3, 0.2};
  const auto term = terminal_record(1.0025, 59.0025, 50.0, err);
  const NavRunResult a = compare_run(term, ref);
  const NavRunResult b = evaluate_run(align_records(term, ref));
  EXPECT_EQ(a.epochs, b.epochs);
  EXPECT_DOUBLE_EQ(a.position.deviation_m, b.position.deviation_m);
  EXPECT_DOUBLE_EQ(a.position.cep50_m, b.position.cep50_m);
  EXPECT_DOUBLE_EQ(a.position.r95_m, b.position.r95_m);
  EXPECT_DOUBLE_EQ(a.velocity.north.std, b.velocity.north.std);
  EXPECT_DOUBLE_EQ(a.attitude.deviation_rad, b.attitude.deviation_rad);
  EXPECT_DOUBLE_EQ(a.time_offset.offset_s, b.time_offset.offset_s);
  EXPECT_DOUBLE_EQ(a.reference_speed_mean_mps, b.reference_speed_mean_mps);
}

// Guards: a straight constant-velocity drive cannot separate an offset from a
// bias: the estimate is declared unobservable, not invented.
TEST(RecordCompare, TimeOffsetUnobservableWithoutVelocityChange) {
  const auto lc = local_cartesian();
  std::vector<NavEpoch> ref, term;
  for (int k = 0; k <= 2000; ++k) {
    const double t = k * 0.01;
    State s{{5.0 * t, 0.0, 0.0}, {5.0, 0.0, 0.0}, std::numbers::pi / 2, 0.0, 0.0};
    ref.push_back(make_epoch(kT0 + k * 10'000'000LL, s, lc));
    if (k % 2 == 0 && k > 0 && k < 2000) {
      s.p.x() += 1.0;
      term.push_back(make_epoch(kT0 + k * 10'000'000LL + 1'000'000, s, lc));
    }
  }
  const NavRunResult r = compare_run(term, ref);
  EXPECT_FALSE(r.time_offset.observable);
  EXPECT_TRUE(std::isnan(r.time_offset.offset_s));
}

// Guards: the lever arm is applied in the reference body frame with navcal's
// body axes (frames.hpp: x forward, y left, z up) and the reference attitude,
// for position and velocity. The test builds C_b_n as frames.hpp writes it,
// R_z(π/2 − ψ)·R_y(−θ)·R_x(φ), independently of the implementation's NED form.
TEST(RecordCompare, LeverArm) {
  const auto ref = reference_record(60.0);
  const auto lc = local_cartesian();
  const Eigen::Vector3d l_b(1.5, -0.4, 0.8);  // forward, right, up of the reference point
  auto C_b_enu = [&](const State& s) {
    return Eigen::Matrix3d(Eigen::AngleAxisd(std::numbers::pi / 2 - s.heading, Eigen::Vector3d::UnitZ()) *
                           Eigen::AngleAxisd(-s.pitch, Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(s.roll, Eigen::Vector3d::UnitX()));
  };
  std::vector<NavEpoch> term;
  for (double t = 1.0025; t < 59.0; t += 0.05) {
    State s = trajectory(t);
    const double h = 1e-4;
    s.v += (C_b_enu(trajectory(t + h)) * l_b - C_b_enu(trajectory(t - h)) * l_b) / (2 * h);
    s.p += C_b_enu(s) * l_b;
    term.push_back(make_epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), s, lc));
  }
  NavCompareOptions o;
  const NavRunResult without = compare_run(term, ref, o);
  EXPECT_GT(without.position.deviation_m, 1.0);
  o.lever_arm_b_m = l_b;
  const NavRunResult with = compare_run(term, ref, o);
  EXPECT_LT(with.position.deviation_m, 1e-4);
  EXPECT_LT(with.velocity.deviation_mps, 2e-3);
  EXPECT_LT(without.velocity.deviation_mps * 0.1, without.velocity.deviation_mps - with.velocity.deviation_mps);
}

// Guards: the lever-arm axes by hand: heading 90° (x east, y-left north), rolled
// 30° right side down, so a point 1 m to the left lies north and 0.5 m up.
TEST(RecordCompare, LeverArmAxesByHand) {
  const auto lc = local_cartesian();
  std::vector<NavEpoch> ref, term;
  const double roll = deg_to_rad(30.0);
  for (int k = 0; k <= 100; ++k) {
    State s{{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, std::numbers::pi / 2, 0.0, roll};
    ref.push_back(make_epoch(kT0 + k * 10'000'000LL, s, lc));
    s.p = {0.0, std::cos(roll), std::sin(roll)};
    if (k > 0 && k < 100) term.push_back(make_epoch(kT0 + k * 10'000'000LL + 3'000'000, s, lc));
  }
  NavCompareOptions o;
  o.lever_arm_b_m = {0.0, 1.0, 0.0};
  const NavRunResult r = compare_run(term, ref, o);
  EXPECT_LT(r.position.deviation_m, 1e-6);
  EXPECT_LT(r.velocity.deviation_mps, 1e-6);
}

// Guards: a fixed ENU lever arm (the road test's E,N,U offset) moves the
// reference position by exactly that vector, whatever the attitude, and leaves
// velocity alone.
TEST(RecordCompare, EnuLeverArm) {
  const auto ref = reference_record(60.0);
  const auto lc = local_cartesian();
  const Eigen::Vector3d l_enu(1.0, -2.0, 0.5);
  std::vector<NavEpoch> term;
  for (double t = 1.0025; t < 59.0; t += 0.05) {
    State s = trajectory(t);
    s.p += l_enu;
    term.push_back(make_epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), s, lc));
  }
  NavCompareOptions o;
  const NavRunResult without = compare_run(term, ref, o);
  EXPECT_NEAR(without.position.east.mean, 1.0, 1e-4);
  EXPECT_NEAR(without.position.north.mean, -2.0, 1e-4);
  EXPECT_NEAR(without.position.up.mean, 0.5, 1e-4);
  o.lever_arm_enu_m = l_enu;
  const NavRunResult with = compare_run(term, ref, o);
  EXPECT_LT(with.position.deviation_m, 1e-4);
  EXPECT_NEAR(with.velocity.deviation_mps, without.velocity.deviation_mps, 1e-12);
  o.lever_arm_enu_m = {std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0};
  EXPECT_THROW(compare_run(term, ref, o), std::invalid_argument);
}

// Guards: attitude interpolation across the 0/2π heading wrap, on unwrapped
// angles and by slerp, gives the (zero) truth error, not ±2π artefacts.
TEST(RecordCompare, AttitudeInterpolationAcrossHeadingWrap) {
  const auto ref = reference_record(140.0, 50.0);  // heading passes 2π → 0 at t ≈ 125.7 s
  const auto term = terminal_record(100.01, 139.99, 10.0, {});
  for (auto mode : {AttitudeInterpolation::UnwrappedAngles, AttitudeInterpolation::Slerp}) {
    NavCompareOptions o;
    o.attitude = mode;
    const AlignedRecord a = align_records(term, ref, o);
    double worst = 0.0;
    for (const auto& e : a.epochs) worst = std::max(worst, e.attitude_error_rad.cwiseAbs().maxCoeff());
    EXPECT_LT(worst, 1e-4) << static_cast<int>(mode);
  }
}

// Guards: terminal epochs outside the reference are never extrapolated: either
// the comparison refuses, or they are dropped and counted.
TEST(RecordCompare, NeverExtrapolates) {
  const auto ref = reference_record(30.0);
  const auto term = terminal_record(10.0025, 35.0025, 10.0, {});
  try {
    compare_run(term, ref);
    FAIL() << "a terminal span beyond the truth was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("does not cover"), std::string::npos) << e.what();
  }
  NavCompareOptions o;
  o.span = ReferenceSpan::DropOutside;
  const AlignedRecord a = align_records(term, ref, o);
  EXPECT_EQ(a.dropped_outside, 51u);  // 30.0025, 30.1025, … 35.0025 s
  EXPECT_EQ(a.epochs.size(), term.size() - 51u);
  for (const auto& e : a.epochs) EXPECT_LE(e.t, ref.back().t);
  // An epoch exactly on the last reference epoch is used as is.
  auto exact = terminal_record(10.0, 30.0, 10.0, {});
  const AlignedRecord b = align_records(exact, ref);
  EXPECT_EQ(b.epochs.back().t, ref.back().t);
  EXPECT_LT(b.epochs.back().position_error_enu_m.norm(), 1e-6);
}

// Guards: reference gaps larger than the limit drop the epochs inside them.
TEST(RecordCompare, DropsEpochsAcrossReferenceGaps) {
  auto ref = reference_record(60.0);
  // remove the truth in (20 s, 20.5 s)
  std::erase_if(ref, [](const NavEpoch& e) {
    const double t = seconds_between(kT0, e.t);
    return t > 20.0 + 1e-6 && t < 20.5 - 1e-6;
  });
  const auto term = terminal_record(10.0025, 50.0025, 100.0, {});
  const AlignedRecord a = align_records(term, ref);
  EXPECT_EQ(a.dropped_gap, 50u);
  for (const auto& e : a.epochs) {
    const double t = seconds_between(kT0, e.t);
    EXPECT_FALSE(t > 20.0 && t < 20.5) << t;
  }
  NavCompareOptions wide;
  wide.max_reference_gap_s = 1.0;
  EXPECT_EQ(align_records(term, ref, wide).dropped_gap, 0u);
}

// Guards: precision (2), (5), (8) is the ddof = 1 spread of the per-run mean errors.
TEST(RecordCompare, PrecisionAcrossRuns) {
  const auto ref = reference_record(40.0);
  std::vector<NavRunResult> runs;
  const double east[3] = {1.0, 2.0, 4.0};
  const double vnorth[3] = {0.0, 0.1, 0.2};
  const double roll[3] = {0.001, 0.002, 0.003};
  for (int k = 0; k < 3; ++k) {
    TerminalErrors e;
    e.dp = {east[k], 0.0, 0.0};
    e.dv = {0.0, vnorth[k], 0.0};
    e.datt = {0.0, 0.0, roll[k]};
    runs.push_back(compare_run(terminal_record(1.0025, 39.0025, 50.0, e), ref));
  }
  const NavPrecision p = precision_across_runs(runs);
  EXPECT_EQ(p.runs, 3u);
  const double s_e = std::sqrt(((1 - 7 / 3.0) * (1 - 7 / 3.0) + (2 - 7 / 3.0) * (2 - 7 / 3.0) +
                                (4 - 7 / 3.0) * (4 - 7 / 3.0)) / 2.0);
  EXPECT_NEAR(p.position_axis_m.x(), s_e, 1e-5);
  EXPECT_NEAR(p.position_m, s_e, 1e-5);
  EXPECT_NEAR(p.horizontal_m, s_e, 1e-5);
  EXPECT_NEAR(p.vertical_m, 0.0, 1e-5);
  EXPECT_NEAR(p.velocity_mps, 0.1, 1e-4);
  EXPECT_NEAR(p.attitude_rad, 0.001, 1e-7);
  EXPECT_THROW(precision_across_runs(std::span<const NavRunResult>(runs.data(), 1)), std::invalid_argument);
}

// Guards: CEP50 and R95 are the empirical quantiles of the horizontal error.
TEST(RecordCompare, Cep50AndR95) {
  const auto ref = reference_record(30.0);
  const auto lc = local_cartesian();
  std::vector<NavEpoch> term;
  for (int k = 0; k <= 100; ++k) {  // horizontal errors 0, 0.01, …, 1.00 m (shuffled order)
    const int j = (k * 37) % 101;
    const double t = 1.0025 + 0.2 * k;
    State s = trajectory(t);
    s.p += Eigen::Vector3d(0.6, 0.8, 0.0) * (0.01 * j);
    term.push_back(make_epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), s, lc));
  }
  const NavRunResult r = compare_run(term, ref);
  EXPECT_NEAR(r.position.cep50_m, 0.50, 1e-5);
  EXPECT_NEAR(r.position.r95_m, 0.95, 1e-5);
}

// Guards: the hold error (9) at the hold times after the cut, its RMS and
// maximum over the interval, and the cut found from the solution flags.
TEST(OutageHold, ErrorsAfterTheCut) {
  const auto ref = reference_record(100.0);
  const auto lc = local_cartesian();
  const double cut_s = 30.0, a = 0.01;  // east error 0.5·a·τ² after the cut
  std::vector<NavEpoch> term;
  for (int k = 0; k <= 950; ++k) {
    const double t = 2.0 + 0.1 * k;
    const double tau = std::max(0.0, t - cut_s);
    NavEpoch e = displaced_local(make_epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), trajectory(t), lc),
                                 {0.5 * a * tau * tau, 0.0, 0.0});
    e.solution = t >= cut_s - 1e-9 ? NavSolution::InertialOnly : NavSolution::RtkFixed;
    term.push_back(e);
  }
  const GpsTimeNs cut_t = kT0 + static_cast<GpsTimeNs>(cut_s * 1e9);
  EXPECT_EQ(find_outage_cut(term), cut_t);
  OutageOptions oo;
  oo.after_s = {10.0, 10.05, 60.0, 600.0};
  const OutageHold h = outage_hold(term, ref, oo);
  EXPECT_TRUE(h.cut_detected);
  EXPECT_EQ(h.cut_t, cut_t);
  ASSERT_EQ(h.hold.size(), 4u);
  EXPECT_TRUE(h.hold[0].available);
  EXPECT_NEAR(h.hold[0].error_3d_m, 0.5, 1e-5);
  EXPECT_NEAR(h.hold[0].horizontal_m, 0.5, 1e-5);
  EXPECT_NEAR(h.hold[0].vertical_m, 0.0, 1e-5);
  // 10.05 s falls between terminal epochs: linear between 10.0 and 10.1 s
  EXPECT_NEAR(h.hold[1].error_3d_m, 0.5 * (0.5 * a * 100.0 + 0.5 * a * 10.1 * 10.1), 1e-5);
  EXPECT_NEAR(h.hold[2].error_3d_m, 0.5 * a * 3600.0, 1e-4);
  EXPECT_NEAR(h.hold[2].max_3d_m, 18.0, 1e-4);
  double sq = 0.0;
  int n = 0;
  for (int k = 0; k <= 600; ++k, ++n) {
    const double tau = 0.1 * k;
    sq += std::pow(0.5 * a * tau * tau, 2);
  }
  EXPECT_EQ(h.hold[2].epochs, static_cast<std::size_t>(n));
  EXPECT_NEAR(h.hold[2].rms_3d_m, std::sqrt(sq / n), 1e-4);
  EXPECT_FALSE(h.hold[3].available);  // the record ends 67 s after the cut
  EXPECT_TRUE(std::isnan(h.hold[3].error_3d_m));

  // An explicit cut overrides the flags.
  OutageOptions given;
  given.cut_t = cut_t - 5 * kNsPerSecond;
  given.after_s = {5.0};
  const OutageHold g = outage_hold(term, ref, given);
  EXPECT_FALSE(g.cut_detected);
  EXPECT_NEAR(g.hold[0].error_3d_m, 0.0, 1e-5);

  // No inertial-only epoch: the cut must be given.
  for (auto& e : term) e.solution = NavSolution::RtkFixed;
  EXPECT_THROW(find_outage_cut(term), std::invalid_argument);
  EXPECT_THROW(outage_hold(term, ref), std::invalid_argument);
}

// Guards: the road variant uses the station-centred frame and warns below
// 1200 points and below 0.5 m/s.
TEST(RoadTest, StationFrameAndWarnings) {
  const auto ref = reference_record(200.0, 100.0);
  TerminalErrors err;
  err.dp = {0.2, 0.1, -0.3};
  err.datt = {0.001, 0.0, 0.0};
  RoadTestOptions o;
  o.station = EnuOrigin{kOrigin.lat_rad + 1e-5, kOrigin.lon_rad - 1e-5, 5.0};
  const RoadTestResult few = road_test(terminal_record(1.0, 100.9, 10.0, err), ref, o);
  EXPECT_EQ(few.points, 1000u);
  EXPECT_TRUE(few.few_points_warning);
  EXPECT_FALSE(few.low_speed_warning);
  EXPECT_NEAR(few.mean_speed_mps, 10.0, 0.01);
  EXPECT_DOUBLE_EQ(few.station.lat_rad, o.station->lat_rad);
  EXPECT_NEAR(few.position_deviation_m, err.dp.norm(), 1e-4);
  EXPECT_NEAR(few.attitude_deviation_rad, 0.001, 1e-7);
  const RoadTestResult enough = road_test(terminal_record(1.0, 150.9, 10.0, err), ref, o);
  EXPECT_EQ(enough.points, 1500u);
  EXPECT_FALSE(enough.few_points_warning);
}

// ---------------------------------------------------------------------------
// The frame of the east/north/up split (DESIGN.md, Data): a long straight run.

/// A drive due north at 20 m/s from kOrigin along the meridian, 10 Hz: position
/// at t [s] (the height constant).
NavEpoch north_run_epoch(double t_s) {
  const double speed = 20.0;
  const double M = 6'335'439.0 / std::pow(1.0 - 0.00669437999014 * std::pow(std::sin(kOrigin.lat_rad), 2), 1.5);
  NavEpoch e;
  e.t = kT0 + static_cast<GpsTimeNs>(std::llround(t_s * 1e9));
  e.lat_rad = kOrigin.lat_rad + speed * t_s / M;
  e.lon_rad = kOrigin.lon_rad;
  e.height_m = kOrigin.height_m;
  e.v_enu_mps = {0.0, speed, 0.0};
  e.heading_rad = e.pitch_rad = e.roll_rad = 0.0;
  e.solution = NavSolution::RtkFixed;
  return e;
}

/// Truth at 10 Hz over [0, duration] and a terminal at 10 Hz between its epochs
/// (+0.05 s) with the error `error(t)` in the local level of the truth.
template <class Error>
std::pair<std::vector<NavEpoch>, std::vector<NavEpoch>> north_run(double duration_s, Error&& error) {
  std::vector<NavEpoch> ref, term;
  for (int k = 0; k <= static_cast<int>(duration_s * 10.0); ++k) ref.push_back(north_run_epoch(0.1 * k));
  for (int k = 0; k < static_cast<int>(duration_s * 10.0); ++k) {
    const double t = 0.1 * k + 0.05;
    term.push_back(displaced_local(north_run_epoch(t), error(t)));
  }
  return {ref, term};
}

// Guards: a pure height error over a 72 km straight run stays vertical at every
// distance: the vertical error does not change and the horizontal one is zero
// (in a frame fixed at the start, "up" would tilt by 11 mrad at the end and move
// 5 cm of the 5 m into the horizontal, which the last check shows).
TEST(RecordCompareFrame, PureHeightErrorStaysVerticalOverALongRun) {
  const auto [ref, term] = north_run(3600.0, [](double) { return Eigen::Vector3d(0.0, 0.0, 5.0); });
  const AlignedRecord a = align_records(term, ref);
  EXPECT_EQ(a.error_frame, ErrorFrame::LocalLevel);
  ASSERT_EQ(a.epochs.size(), term.size());
  double worst_up = 0.0, worst_h = 0.0;
  for (const auto& e : a.epochs) {
    worst_up = std::max(worst_up, std::abs(e.position_error_enu_m.z() - 5.0));
    worst_h = std::max(worst_h, e.position_error_enu_m.head<2>().norm());
  }
  EXPECT_LT(worst_up, 1e-6);
  EXPECT_LT(worst_h, 1e-6);
  const NavRunResult r = compare_run(term, ref);
  EXPECT_EQ(r.error_frame, ErrorFrame::LocalLevel);
  EXPECT_NEAR(r.position.vertical_rms_m, 5.0, 1e-6);
  EXPECT_NEAR(r.position.up.mean, 5.0, 1e-6);
  EXPECT_LT(r.position.horizontal_rms_m, 1e-6);
  EXPECT_LT(r.position.r95_m, 1e-6);
  EXPECT_NEAR(r.position.deviation_m, 5.0, 1e-6);

  // The station-centred frame, asked for: the same 3-D figure, and the tilt shows.
  NavCompareOptions station;
  station.error_frame = ErrorFrame::StationCentred;
  const AlignedRecord s = align_records(term, ref, station);
  EXPECT_EQ(s.error_frame, ErrorFrame::StationCentred);
  const double tilt = 72'000.0 / 6.38e6;
  EXPECT_NEAR(s.epochs.back().position_error_enu_m.y(), 5.0 * tilt, 5e-3);  // up there leans north
  const NavRunResult rs = compare_run(term, ref, station);
  EXPECT_NEAR(rs.position.deviation_m, r.position.deviation_m, 1e-9);
  EXPECT_GT(rs.position.horizontal_rms_m, 0.02);
}

// Guards: a pure horizontal error (200 m along track, 50 m across) shows no
// vertical error anywhere on the run; a frame fixed at the start would show
// 200 m × 11 mrad ≈ 2.3 m of it as "vertical" at the end.
TEST(RecordCompareFrame, PureHorizontalErrorShowsNoVertical) {
  const auto [ref, term] = north_run(3600.0, [](double) { return Eigen::Vector3d(50.0, 200.0, 0.0); });
  const AlignedRecord a = align_records(term, ref);
  double worst_up = 0.0;
  for (const auto& e : a.epochs) worst_up = std::max(worst_up, std::abs(e.position_error_enu_m.z()));
  EXPECT_LT(worst_up, 1e-6);
  EXPECT_NEAR(a.epochs.back().position_error_enu_m.x(), 50.0, 1e-6);
  EXPECT_NEAR(a.epochs.back().position_error_enu_m.y(), 200.0, 1e-6);
  const NavRunResult r = compare_run(term, ref);
  EXPECT_LT(r.position.vertical_rms_m, 1e-6);
  EXPECT_NEAR(r.position.horizontal_rms_m, std::hypot(50.0, 200.0), 1e-6);
  NavCompareOptions station;
  station.error_frame = ErrorFrame::StationCentred;
  const AlignedRecord s = align_records(term, ref, station);
  EXPECT_GT(std::abs(s.epochs.back().position_error_enu_m.z()), 2.0);
}

// Guards: the hold error after an hour-long outage on a 72 km drive, with 200 m
// of horizontal drift and a height error growing to 7.2 m: the vertical hold
// error is the terminal's height error, 7.2 m (the fixed-origin frame
// gave 6.3 m here), and the horizontal one the 200 m.
TEST(RecordCompareFrame, OutageHoldVerticalIsTheHeightError) {
  const double cut_s = 100.0, hold_s = 3600.0;
  auto error = [&](double t) {
    const double tau = std::max(0.0, t - cut_s) / hold_s;
    return Eigen::Vector3d(0.0, 200.0 * tau * tau, 7.2 * tau);
  };
  auto [ref, term] = north_run(cut_s + hold_s + 10.0, error);
  for (auto& e : term)
    e.solution = seconds_between(kT0, e.t) >= cut_s ? NavSolution::InertialOnly : NavSolution::RtkFixed;
  OutageOptions oo;
  oo.cut_t = kT0 + static_cast<GpsTimeNs>(cut_s * 1e9);
  oo.after_s = {hold_s};
  const OutageHold h = outage_hold(term, ref, oo);
  ASSERT_TRUE(h.hold.at(0).available);
  EXPECT_EQ(h.error_frame, ErrorFrame::LocalLevel);
  EXPECT_NEAR(h.hold[0].vertical_m, 7.2, 1e-5);
  EXPECT_NEAR(h.hold[0].horizontal_m, 200.0, 1e-4);
  EXPECT_NEAR(h.hold[0].error_3d_m, std::hypot(200.0, 7.2), 1e-4);
}

// Guards: the road test's (3) is the same in either frame; its split follows
// the frame asked for (local level by default).
TEST(RoadTest, FrameOfTheSplit) {
  const auto [ref, term] = north_run(3000.0, [](double) { return Eigen::Vector3d(0.0, 0.0, 1.0); });
  RoadTestOptions o;
  const RoadTestResult local = road_test(term, ref, o);
  EXPECT_EQ(local.run.error_frame, ErrorFrame::LocalLevel);
  EXPECT_NEAR(local.run.position.vertical_rms_m, 1.0, 1e-6);
  EXPECT_LT(local.run.position.horizontal_rms_m, 1e-6);
  o.compare.error_frame = ErrorFrame::StationCentred;
  const RoadTestResult station = road_test(term, ref, o);
  EXPECT_EQ(station.run.error_frame, ErrorFrame::StationCentred);
  EXPECT_NEAR(station.position_deviation_m, local.position_deviation_m, 1e-9);
  EXPECT_GT(station.run.position.horizontal_rms_m, 1e-3);
}

// Guards: every malformed input is refused with a message naming the problem.
TEST(RecordCompare, Errors) {
  const auto ref = reference_record(20.0);
  const auto good = terminal_record(1.0025, 19.0025, 10.0, {});
  auto expect_msg = [](auto&& f, const std::string& needle) {
    try {
      f();
      ADD_FAILURE() << "accepted; expected an error mentioning '" << needle << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  auto t = good;
  t[5].lat_rad = kNaN;
  expect_msg([&] { compare_run(t, ref); }, "epoch 5");
  t = good;
  t[7].v_enu_mps.x() = std::numeric_limits<double>::infinity();
  expect_msg([&] { compare_run(t, ref); }, "not finite");
  t = good;
  t[9].heading_rad = kNaN;
  t[9].pitch_rad = kNaN;
  t[9].roll_rad = kNaN;
  expect_msg([&] { compare_run(t, ref); }, "lacks attitude");
  t = good;
  std::swap(t[3], t[4]);
  expect_msg([&] { compare_run(t, ref); }, "earlier");
  t = good;
  t[4].t = t[3].t;
  expect_msg([&] { compare_run(t, ref); }, "duplicated");
  auto r = ref;
  r[100].t = r[99].t;
  expect_msg([&] { compare_run(good, r); }, "reference record");
  expect_msg([&] { compare_run(std::vector<NavEpoch>{}, ref); }, "empty");
  // Entirely after the truth.
  const auto late = terminal_record(30.0, 40.0, 10.0, {});
  NavCompareOptions drop;
  drop.span = ReferenceSpan::DropOutside;
  expect_msg([&] { compare_run(late, ref, drop); }, "empty overlap");
  // Every epoch in a gap.
  const std::vector<NavEpoch> sparse{ref.front(), ref.back()};
  expect_msg([&] { compare_run(good, sparse); }, "gap");
  // A lever arm without reference attitude.
  auto no_att = ref;
  for (auto& e : no_att) e.heading_rad = e.pitch_rad = e.roll_rad = kNaN;
  NavCompareOptions lever;
  lever.lever_arm_b_m = {1.0, 0.0, 0.0};
  expect_msg([&] { compare_run(good, no_att, lever); }, "lever arm");
  // Nothing in common.
  auto only_pos = good;
  for (auto& e : only_pos) e.v_enu_mps.setConstant(kNaN);
  auto only_vel = ref;
  for (auto& e : only_vel) e.lat_rad = e.lon_rad = e.height_m = kNaN;
  for (auto& e : only_vel) e.heading_rad = e.pitch_rad = e.roll_rad = kNaN;
  for (auto& e : only_pos) e.heading_rad = e.pitch_rad = e.roll_rad = kNaN;
  expect_msg([&] { compare_run(only_pos, only_vel); }, "share no quantity");
  NavCompareOptions bad;
  bad.max_reference_gap_s = 0.0;
  EXPECT_THROW(compare_run(good, ref, bad), std::invalid_argument);
  // Epochs flagged None are skipped, not errors.
  t = good;
  t[2].solution = NavSolution::None;
  t[2].lat_rad = kNaN;
  const AlignedRecord a = align_records(t, ref);
  EXPECT_EQ(a.dropped_no_solution, 1u);
  EXPECT_EQ(a.epochs.size(), good.size() - 1);
}

}  // namespace
}  // namespace navcal::core
