// Turntable estimators (SPEC §7.2.2–7.2.4, accelerometer six-position and
// 12-parameter fit): hand-computed cases, refusals, and for every budget a
// Monte Carlo of the same measurement model (JJF 1059.2): the budget's u_c
// against the simulated standard deviation, and the coverage of the stated U.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/earth.hpp"
#include "navcal/core/imu_error_model.hpp"
#include "navcal/core/scale_factor.hpp"
#include "navcal/core/turntable_estimators.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Running mean / standard deviation of simulated errors and the budget's u_c.
struct McStats {
  int n = 0;
  double sum = 0.0;
  double sum_sq = 0.0;
  double uc_sum = 0.0;
  int covered = 0;
  void add(double error, double uc, double U) {
    ++n;
    sum += error;
    sum_sq += error * error;
    uc_sum += uc;
    if (std::abs(error) <= U) ++covered;
  }
  double sd() const {
    const double m = sum / n;
    return std::sqrt((sum_sq - n * m * m) / (n - 1));
  }
  double mean_uc() const { return uc_sum / n; }
  double coverage() const { return static_cast<double>(covered) / n; }
};

/// The checks every Monte Carlo below makes: u_c within 12 % of the simulated
/// standard deviation, coverage of U within [0.92, 0.985] (binomial sd 0.7 % at
/// 1000 trials: the band is about 4σ below and 5σ above 95 %).
void expect_mc_agrees(const McStats& s, const std::string& what) {
  SCOPED_TRACE(what);
  std::printf("  MC %-22s u_c/sd = %.3f  coverage = %.3f\n", what.c_str(), s.mean_uc() / s.sd(), s.coverage());
  EXPECT_NEAR(s.mean_uc() / s.sd(), 1.0, 0.12) << "u_c " << s.mean_uc() << " vs MC sd " << s.sd();
  EXPECT_GE(s.coverage(), 0.92);
  EXPECT_LE(s.coverage(), 0.985);
}

/// Share of u_c² from Type B components: the Monte Carlo tests below are set up
/// so that both kinds matter (a budget dominated by one rectangular term would
/// cover 100 % with k = 2 and test nothing about the others).
double type_b_share(const UncertaintyBudget& b) {
  double all = 0.0;
  double type_b = 0.0;
  for (const auto& c : b.components()) {
    const double v = c.contribution() * c.contribution();
    all += v;
    if (c.type == UncertaintyType::B) type_b += v;
  }
  return type_b / all;
}

void expect_mixed_budget(const UncertaintyBudget& b, const std::string& what) {
  const double share = type_b_share(b);
  std::printf("  MC %-22s Type B share of u_c^2 = %.2f\n", what.c_str(), share);
  EXPECT_GT(share, 0.15) << what;
  EXPECT_LT(share, 0.85) << what;
}

/// Samples drawn uniformly in [−a, a].
double rect(std::mt19937_64& rng, double a) { return std::uniform_real_distribution<double>(-a, a)(rng); }

// ---------------------------------------------------------------------------
// Frames

// Guards: the table azimuth is clockwise from above (SPEC: +z up, ψ = 0 is X east,
// Y north), so at ψ = 90° X points south and Y east.
TEST(TurntableFrames, AzimuthIsClockwiseFromAbove) {
  const Eigen::Matrix3d C0 = C_b_n_on_table(AxisUp::PlusZ, 0.0);
  EXPECT_TRUE(C0.isApprox(Eigen::Matrix3d::Identity(), 1e-15));
  const Eigen::Matrix3d C = C_b_n_on_table(AxisUp::PlusZ, deg_to_rad(90.0));
  EXPECT_TRUE((C * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
  EXPECT_TRUE((C * Eigen::Vector3d::UnitY()).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  EXPECT_TRUE((C_b_n_on_table(AxisUp::MinusX, 1.0) * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));
  EXPECT_TRUE(up_in_body(AxisUp::MinusY).isApprox(-Eigen::Vector3d::UnitY(), 1e-15));
  EXPECT_THROW(C_b_n_on_table(static_cast<AxisUp>(7), 0.0), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// Whole-turn mean

// Guards: 36 °/s at 10 Hz is 100 samples per turn; 25 s of data hold 2 whole turns,
// so exactly 200 samples are used and a once-per-turn sinusoid averages to zero.
TEST(WholeTurnMean, UsesWholeTurnsOnly) {
  std::vector<TableSample> s;
  const double w = dps_to_radps(36.0);
  for (int k = 0; k < 250; ++k) {
    const double t = 0.1 * k;
    s.push_back({t, w, Eigen::Vector3d(2.0 + 0.5 * std::cos(w * t + 0.3), 1.0, -3.0 + 0.5 * std::sin(w * t))});
  }
  const WholeTurnMean r = whole_turn_mean(s);
  EXPECT_EQ(r.turns, 2);
  EXPECT_EQ(r.samples, 200);
  EXPECT_NEAR(r.mean[0], 2.0, 1e-12);
  EXPECT_NEAR(r.mean[1], 1.0, 1e-12);
  EXPECT_NEAR(r.mean[2], -3.0, 1e-12);
  EXPECT_NEAR(r.mean_rate_radps, w, 1e-14);
  EXPECT_NEAR(r.covered_angle_rad, 4.0 * kPi, 1e-9);
  EXPECT_LT(r.uncancelled_fraction, 1e-9);
  // std of the mean of a sinusoid of amplitude 0.5 over whole turns: s = 0.5/√2·√(n/(n−1)).
  EXPECT_NEAR(r.std_of_mean[0], 0.5 / std::sqrt(2.0) * std::sqrt(200.0 / 199.0) / std::sqrt(200.0), 1e-12);
  EXPECT_EQ(r.std_of_mean[1], 0.0);
}

// Guards: with less than one turn every sample is used, turns = 0, and the bound on
// the uncancelled sinusoid is |2 sin(Θ/2)/Θ|.
TEST(WholeTurnMean, LessThanOneTurnUsesAll) {
  std::vector<TableSample> s;
  const double w = dps_to_radps(1.0);
  for (int k = 0; k < 100; ++k) s.push_back({0.5 * k, w, Eigen::Vector3d::Constant(k)});
  const WholeTurnMean r = whole_turn_mean(s);
  EXPECT_EQ(r.turns, 0);
  EXPECT_EQ(r.samples, 100);
  const double th = w * 100 * 0.5;
  EXPECT_NEAR(r.covered_angle_rad, th, 1e-12);
  EXPECT_NEAR(r.uncancelled_fraction, 2.0 * std::sin(th / 2) / th, 1e-12);
  std::vector<TableSample> still = {{0.0, 0.0, Eigen::Vector3d::Zero()}, {1.0, 0.0, Eigen::Vector3d::Ones()}};
  EXPECT_EQ(whole_turn_mean(still).uncancelled_fraction, 1.0);
}

// Guards: refusals name the problem instead of averaging garbage.
TEST(WholeTurnMean, RefusesBadInput) {
  std::vector<TableSample> one = {{0.0, 1.0, Eigen::Vector3d::Zero()}};
  EXPECT_THROW(whole_turn_mean(one), std::invalid_argument);
  std::vector<TableSample> dup = {{0.0, 1.0, Eigen::Vector3d::Zero()}, {0.0, 1.0, Eigen::Vector3d::Zero()}};
  EXPECT_THROW(whole_turn_mean(dup), std::invalid_argument);
  std::vector<TableSample> back = {{1.0, 1.0, Eigen::Vector3d::Zero()}, {0.5, 1.0, Eigen::Vector3d::Zero()}};
  EXPECT_THROW(whole_turn_mean(back), std::invalid_argument);
  std::vector<TableSample> nan = {{0.0, 1.0, Eigen::Vector3d::Zero()}, {1.0, 1.0, Eigen::Vector3d(kNaN, 0, 0)}};
  EXPECT_THROW(whole_turn_mean(nan), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// Scale-factor repeatability

ScaleFactorResult run_with_K(double K, double type_b_u) {
  ScaleFactorResult r{};
  r.K = K;
  r.K_budget.add(UncertaintyComponent{"table", UncertaintyType::B, Distribution::Normal, type_b_u, 1.0,
                                      std::numeric_limits<double>::infinity()});
  r.K_budget.add(type_a("fit", 1e-6, 10));
  return r;
}

// Guards: K̄, s(ddof = 1), s/K̄ in ppm and both budgets, by hand:
// K = 1.0001, 1.0003, 1.0002 → K̄ = 1.0002, s = 1e-4, repeatability = 99.980004 ppm,
// u(rep) = rep/√(2·2) with ν = 2; u_A(K̄) = 1e-4/√3, Type B = the largest run's.
TEST(ScaleFactorRepeatability, HandComputed) {
  const std::vector<ScaleFactorResult> runs = {run_with_K(1.0001, 2e-6), run_with_K(1.0003, 3e-6),
                                               run_with_K(1.0002, 1e-6)};
  const auto r = scale_factor_repeatability(runs);
  EXPECT_EQ(r.runs, 3);
  EXPECT_NEAR(r.mean_K, 1.0002, 1e-14);
  EXPECT_NEAR(r.std_K, 1e-4, 1e-13);
  EXPECT_NEAR(r.repeatability_ppm.value, 1e-4 / 1.0002 * 1e6, 1e-7);
  ASSERT_EQ(r.repeatability_ppm.budget.components().size(), 1u);
  EXPECT_NEAR(r.repeatability_ppm.standard_uncertainty(), r.repeatability_ppm.value / 2.0, 1e-9);
  EXPECT_DOUBLE_EQ(r.repeatability_ppm.budget.effective_degrees_of_freedom(), 2.0);
  ASSERT_EQ(r.mean_K_estimate.budget.components().size(), 2u);
  EXPECT_NEAR(r.mean_K_estimate.budget.components()[0].contribution(), 1e-4 / std::sqrt(3.0), 1e-13);
  EXPECT_NEAR(r.mean_K_estimate.budget.components()[1].contribution(), 3e-6, 1e-18);
  EXPECT_THROW(scale_factor_repeatability(std::vector<ScaleFactorResult>{runs[0]}), std::invalid_argument);
}

// Guards: the repeatability budget (GUM E.4.3) against a Monte Carlo of 30 runs of
// a real rate-table fit per trial, run-to-run K scatter 50 ppm: u_c of the
// repeatability and of K̄ agree with the simulated spread, and U covers the truth.
TEST(ScaleFactorRepeatability, MonteCarloAgreesWithBudget) {
  std::mt19937_64 rng(7201);
  const double K0 = 1.0 + 100e-6;
  const double sigma_run = 50e-6;
  std::normal_distribution<double> run_scatter(0.0, sigma_run);
  std::normal_distribution<double> noise(0.0, dps_to_radps(0.001));
  const int runs = 30;
  McStats rep;
  McStats mean;
  for (int t = 0; t < 1000; ++t) {
    std::vector<ScaleFactorResult> results;
    for (int r = 0; r < runs; ++r) {
      const double K = K0 + run_scatter(rng);
      ScaleFactorEstimator est;
      for (double dps : {-100.0, -20.0, 20.0, 100.0}) {
        const double w = dps_to_radps(dps);
        est.add({w, K * w + noise(rng), 0.0, 0});
      }
      results.push_back(est.fit());
    }
    const auto r = scale_factor_repeatability(results);
    rep.add(r.repeatability_ppm.value - sigma_run / K0 * 1e6, r.repeatability_ppm.standard_uncertainty(),
            r.repeatability_ppm.expanded_uncertainty());
    // K̄'s Type B (table accuracy) is systematic in the real world; the simulated
    // table has none, so only its Type A part is compared here.
    const double uA = r.mean_K_estimate.budget.components()[0].contribution();
    mean.add(r.mean_K - K0, uA, student_t95(runs - 1) * uA);
  }
  expect_mc_agrees(rep, "repeatability");
  expect_mc_agrees(mean, "mean K");
}

// ---------------------------------------------------------------------------
// Four-position bias

std::vector<StaticPosition> four_positions(AxisUp o, double lat, const GyroErrorModel& m,
                                           const std::vector<double>& headings) {
  std::vector<StaticPosition> out;
  const Eigen::Vector3d w_n = earth_rate_enu_radps(lat);
  const Eigen::Vector3d K = Eigen::Vector3d::Ones() + m.scale_factor_error;
  for (double h : headings) {
    const Eigen::Vector3d w_b = C_b_n_on_table(o, h).transpose() * w_n;
    const Eigen::Vector3d F = m.transfer_matrix() * w_b + K.cwiseProduct(m.bias_radps);
    out.push_back({"psi=" + std::to_string(rad_to_deg(h)), o, h, F, Eigen::Vector3d::Constant(1e-9), 100});
  }
  return out;
}

std::array<ScaleFactorInput, 3> exact_K(const Eigen::Vector3d& K) {
  std::array<ScaleFactorInput, 3> in;
  for (int i = 0; i < 3; ++i) in[static_cast<std::size_t>(i)] = {K[i], 0.0, std::numeric_limits<double>::infinity(), true};
  return in;
}

// Guards: SPEC §7.2.3 by hand: headings 0/90/180/270°, K = 1, L = 0, latitude 30°:
// the horizontal earth rate cancels, B_x = ΣF̄_x/4, B_z = ΣF̄_z/4 − ω_ie sin φ (Z up),
// + ω_ie sin φ for Z down; the Type A parts carry c = 1/(4K) with ν = n − 1.
TEST(FourPositionBias, HandComputed) {
  const double lat = deg_to_rad(30.0);
  GyroErrorModel m;
  m.bias_radps = {dph_to_radps(0.5), dph_to_radps(-0.3), dph_to_radps(0.8)};
  const std::vector<double> h = {0.0, kPi / 2, kPi, 3 * kPi / 2};
  const auto pos = four_positions(AxisUp::PlusZ, lat, m, h);
  double sum_z = 0.0;
  double sum_x = 0.0;
  for (const auto& p : pos) {
    sum_z += p.mean_output[2];
    sum_x += p.mean_output[0];
  }
  const auto r = four_position_gyro_bias(pos, lat, exact_K(Eigen::Vector3d::Ones()), std::nullopt);
  EXPECT_NEAR(r.bias_radps[0].value, sum_x / 4, 1e-18);
  EXPECT_NEAR(r.bias_radps[2].value, sum_z / 4 - kEarthRate_radps * 0.5, 1e-18);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.bias_radps[i].value, m.bias_radps[i], 1e-18);
  EXPECT_NEAR(r.mean_earth_rate_b_radps[2], kEarthRate_radps * 0.5, 1e-18);
  EXPECT_NEAR(r.mean_earth_rate_b_radps.head<2>().norm(), 0.0, 1e-18);
  const auto& comps = r.bias_radps[0].budget.components();
  int type_a = 0;
  for (const auto& c : comps)
    if (c.type == UncertaintyType::A) {
      ++type_a;
      EXPECT_DOUBLE_EQ(c.sensitivity, 0.25);
      EXPECT_DOUBLE_EQ(c.degrees_of_freedom, 99.0);
    }
  EXPECT_EQ(type_a, 4);

  const auto down = four_position_gyro_bias(four_positions(AxisUp::MinusZ, lat, m, h), lat,
                                            exact_K(Eigen::Vector3d::Ones()), std::nullopt);
  double sum_down = 0.0;
  for (const auto& p : four_positions(AxisUp::MinusZ, lat, m, h)) sum_down += p.mean_output[2];
  EXPECT_NEAR(down.bias_radps[2].value, sum_down / 4 + kEarthRate_radps * 0.5, 1e-18);
  EXPECT_NEAR(down.bias_radps[2].value, m.bias_radps[2], 1e-18);
}

// Guards: with K ≠ 1, misalignment and headings not 90° apart, the exact model
// B = K⁻¹F̄ − (I+L)ω̄_b recovers the bias (the draft's formula would not), and the
// vertical earth rate coupled through L_xz is removed when L is given.
TEST(FourPositionBias, ExactModelWithScaleFactorAndMisalignment) {
  const double lat = deg_to_rad(-35.0);
  GyroErrorModel m;
  m.scale_factor_error = {150e-6, -80e-6, 40e-6};
  m.bias_radps = {dph_to_radps(0.2), dph_to_radps(0.4), dph_to_radps(-0.6)};
  m.misalignment_rad << 0, 2e-3, -1e-3, 1.5e-3, 0, 3e-4, -2e-3, 5e-4, 0;
  const std::vector<double> h = {0.1, 1.8, 3.3, 4.9, 5.5};
  const auto pos = four_positions(AxisUp::PlusY, lat, m, h);
  MisalignmentAngles L;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) L.at(i, j).value = m.misalignment_rad(i, j);
  const auto r = four_position_gyro_bias(pos, lat, exact_K(Eigen::Vector3d::Ones() + m.scale_factor_error), L);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.bias_radps[i].value, m.bias_radps[i], 1e-17) << i;
  // Without L the coupled vertical earth rate (L_xy·ω_v for Y up) appears in B_x.
  const auto no_L = four_position_gyro_bias(pos, lat, exact_K(Eigen::Vector3d::Ones() + m.scale_factor_error),
                                            std::nullopt);
  EXPECT_GT(std::abs(no_L.bias_radps[0].value - m.bias_radps[0]), 1e-8);
}

// Guards: refusals: fewer than 4 positions, repeated headings, mixed mounting, NaN.
TEST(FourPositionBias, RefusesIncompleteSets) {
  const double lat = 0.6;
  GyroErrorModel m;
  const auto K = exact_K(Eigen::Vector3d::Ones());
  EXPECT_THROW(four_position_gyro_bias(four_positions(AxisUp::PlusZ, lat, m, {0, 1, 2}), lat, K, std::nullopt),
               std::invalid_argument);
  EXPECT_THROW(four_position_gyro_bias(four_positions(AxisUp::PlusZ, lat, m, {0, 1, 2, 2 + 2 * kPi}), lat, K,
                                       std::nullopt),
               std::invalid_argument);
  auto mixed = four_positions(AxisUp::PlusZ, lat, m, {0, 1, 2, 3});
  mixed[2].orientation = AxisUp::MinusZ;
  EXPECT_THROW(four_position_gyro_bias(mixed, lat, K, std::nullopt), std::invalid_argument);
  auto bad = four_positions(AxisUp::PlusZ, lat, m, {0, 1, 2, 3});
  bad[1].mean_output[0] = kNaN;
  EXPECT_THROW(four_position_gyro_bias(bad, lat, K, std::nullopt), std::invalid_argument);
  EXPECT_THROW(four_position_gyro_bias(four_positions(AxisUp::PlusZ, lat, m, {0, 1, 2, 3}), 2.0, K, std::nullopt),
               std::invalid_argument);
}

// Guards: the bias budget against a Monte Carlo of its own model: white noise
// (GyroSynthesizer), the true K within the nominal ±a, the true L within ±a, the
// true latitude and headings within their half-widths (Type B made large enough to
// matter). u_c agrees with the simulated spread of B − B_true and U covers it.
TEST(FourPositionBias, MonteCarloAgreesWithBudget) {
  std::mt19937_64 rng(7203);
  TurntableUncertaintyModel um;
  um.nominal_scale_factor_half_width = 1e-3;
  um.nominal_misalignment_half_width_rad = 1e-3;
  um.position_half_width_rad = deg_to_rad(0.05);
  um.north_half_width_rad = deg_to_rad(0.05);
  um.latitude_half_width_rad = deg_to_rad(0.03);
  const double lat = deg_to_rad(40.0);
  const std::vector<double> h = {0.0, kPi / 2, kPi, 3 * kPi / 2};
  const int n = 50;
  const double dt = 0.01;
  std::array<ScaleFactorInput, 3> K_in;
  K_in.fill(ScaleFactorInput::nominal(um));
  std::array<McStats, 3> st;
  for (int t = 0; t < 1000; ++t) {
    GyroErrorModel m;
    for (int i = 0; i < 3; ++i) m.scale_factor_error[i] = rect(rng, um.nominal_scale_factor_half_width);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (i != j) m.misalignment_rad(i, j) = rect(rng, um.nominal_misalignment_half_width_rad);
    m.bias_radps = {dph_to_radps(0.3), dph_to_radps(-0.2), dph_to_radps(0.5)};
    m.arw_radpsqrts = 0.5e-7;
    GyroSynthesizer syn(m, rng());
    const double lat_true = lat + rect(rng, um.latitude_half_width_rad);
    const double north = rect(rng, um.north_half_width_rad);
    const Eigen::Vector3d w_n = earth_rate_enu_radps(lat_true);
    std::vector<StaticPosition> pos;
    for (double psi : h) {
      const double psi_true = psi + north + rect(rng, um.position_half_width_rad);
      const Eigen::Vector3d w_b = C_b_n_on_table(AxisUp::PlusZ, psi_true).transpose() * w_n;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d f = syn.sample(w_b, dt);
        sum += f;
        sum_sq += f.cwiseAbs2();
      }
      const Eigen::Vector3d mean = sum / n;
      const Eigen::Vector3d var = (sum_sq - n * mean.cwiseAbs2()) / (n - 1);
      pos.push_back({"p", AxisUp::PlusZ, psi, mean, (var / n).cwiseSqrt(), n});
    }
    const auto r = four_position_gyro_bias(pos, lat, K_in, std::nullopt, um);
    for (int i = 0; i < 3; ++i)
      st[i].add(r.bias_radps[i].value - m.bias_radps[i], r.bias_radps[i].standard_uncertainty(),
                r.bias_radps[i].expanded_uncertainty());
    if (t == 0)
      for (int i = 0; i < 3; ++i) expect_mixed_budget(r.bias_radps[i].budget, "B_" + std::to_string(i));
  }
  expect_mc_agrees(st[0], "B_x");
  expect_mc_agrees(st[1], "B_y");
  expect_mc_agrees(st[2], "B_z");
}

// ---------------------------------------------------------------------------
// Misalignment

// Guards: SPEC §7.2.4 for one ± pair, by hand: L_yx = [F̄_y(+Ω) − F̄_y(−Ω)]/(2K_yΩ);
// K_y = 1.0002, Ω = 1 rad/s, F̄_y = ±1.0002e-3 + 2e-6 → L_yx = 1e-3.
TEST(GyroMisalignment, HandComputedPair) {
  std::vector<RatePoint> pts;
  const Eigen::Vector3d s = Eigen::Vector3d::Constant(1e-7);
  for (int j = 0; j < 3; ++j) {
    const AxisUp o = j == 0 ? AxisUp::PlusX : (j == 1 ? AxisUp::PlusY : AxisUp::PlusZ);
    for (double w : {1.0, -1.0}) {
      Eigen::Vector3d F = Eigen::Vector3d::Constant(2e-6);
      F[j] = w;
      for (int i = 0; i < 3; ++i)
        if (i != j) F[i] += (1.0 + 2e-4 * i) * w * 1e-3 * (1 + i + 3 * j);
      pts.push_back({"r", o, w, F, s, 500});
    }
  }
  std::array<ScaleFactorInput, 3> K;
  for (int i = 0; i < 3; ++i) K[i] = {1.0 + 2e-4 * i, 1e-6, 20.0, true};
  const auto L = gyro_misalignment(pts, K);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) {
        EXPECT_NEAR(L.at(i, j).value, 1e-3 * (1 + i + 3 * j), 1e-15) << i << j;
      }
  // Type A of one ± pair: c = ±1/(2ΩK), two points → u = √2·1e-7/(2K).
  double uA2 = 0.0;
  for (const auto& c : L.yx.budget.components())
    if (c.type == UncertaintyType::A && c.name.find("repeatability") != std::string::npos)
      uA2 += c.contribution() * c.contribution();
  EXPECT_NEAR(std::sqrt(uA2), std::sqrt(2.0) * 1e-7 / (2 * 1.0002), 1e-15);
  // The fixture alignment is always a component (SPEC §7.2.4).
  bool fixture = false;
  for (const auto& c : L.yx.budget.components()) fixture |= c.name.find("fixture") != std::string::npos;
  EXPECT_TRUE(fixture);
  EXPECT_THROW(L.at(1, 1), std::invalid_argument);

  std::vector<RatePoint> one_axis(pts.begin(), pts.begin() + 4);
  EXPECT_THROW(gyro_misalignment(one_axis, K), std::invalid_argument);
}

// Guards: the misalignment budget against a Monte Carlo of its model: noise on
// every rate point, the true K within the nominal ±a, a mounting tilt per vertical
// axis within the fixture half-width, and steps shorter than a whole number of
// turns whose leftover horizontal earth rate has a random phase.
TEST(GyroMisalignment, MonteCarloAgreesWithBudget) {
  std::mt19937_64 rng(7204);
  TurntableUncertaintyModel um;
  um.fixture_half_width_rad = arcsec_to_rad(3.0);
  um.nominal_scale_factor_half_width = 1e-3;
  Eigen::Matrix3d L_true;
  L_true << 0, 8e-4, -5e-4, 1.2e-3, 0, 3e-4, -9e-4, 6e-4, 0;
  const std::vector<double> rates = {-dps_to_radps(100), -dps_to_radps(10), dps_to_radps(10), dps_to_radps(100)};
  const double h_amp = 5e-5;  // horizontal earth rate bound per step (~ω_ie cos φ)
  const double h_frac = 0.6;   // uncancelled fraction
  std::normal_distribution<double> noise(0.0, 1.5e-4);
  std::uniform_real_distribution<double> phase(0.0, 2 * kPi);
  std::array<ScaleFactorInput, 3> K_in;
  K_in.fill(ScaleFactorInput::nominal(um));
  std::vector<McStats> st(9);
  const int n = 40;
  for (int t = 0; t < 1000; ++t) {
    Eigen::Vector3d K;
    for (int i = 0; i < 3; ++i) K[i] = 1.0 + rect(rng, um.nominal_scale_factor_half_width);
    std::vector<RatePoint> pts;
    for (int j = 0; j < 3; ++j) {
      const AxisUp o = j == 0 ? AxisUp::PlusX : (j == 1 ? AxisUp::PlusY : AxisUp::PlusZ);
      Eigen::Vector3d tilt = Eigen::Vector3d::Zero();  // mounting error adds to L_ij, i ≠ j
      for (int i = 0; i < 3; ++i)
        if (i != j) tilt[i] = rect(rng, um.fixture_half_width_rad);
      for (double w : rates) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
        Eigen::Vector3d mean_true;
        for (int i = 0; i < 3; ++i) {
          const double leftover = i == j ? 0.0 : h_amp * h_frac * std::cos(phase(rng));
          mean_true[i] = K[i] * ((i == j ? w : (L_true(i, j) + tilt[i]) * w) + leftover + 1e-6);
        }
        for (int k = 0; k < n; ++k) {
          Eigen::Vector3d f;
          for (int i = 0; i < 3; ++i) f[i] = mean_true[i] + noise(rng);
          sum += f;
          sum_sq += f.cwiseAbs2();
        }
        const Eigen::Vector3d mean = sum / n;
        const Eigen::Vector3d var = (sum_sq - n * mean.cwiseAbs2()) / (n - 1);
        pts.push_back({"r", o, w, mean, (var / n).cwiseSqrt(), n, h_amp * h_frac});
      }
    }
    const auto L = gyro_misalignment(pts, K_in, um);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (i != j) {
          const Estimate& e = L.at(i, j);
          st[3 * i + j].add(e.value - L_true(i, j), e.standard_uncertainty(), e.expanded_uncertainty());
          if (t == 0) expect_mixed_budget(e.budget, "L_" + std::to_string(i) + std::to_string(j));
        }
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) expect_mc_agrees(st[3 * i + j], "L_" + std::to_string(i) + std::to_string(j));
}

// ---------------------------------------------------------------------------
// Accelerometers

struct AccelTruth {
  Eigen::Vector3d b;
  Eigen::Matrix3d S;
};

AccelTruth example_truth() {
  AccelTruth t;
  t.b = {0.012, -0.008, 0.02};
  t.S << 1.0 + 300e-6, 4e-4, -2e-4, -3e-4, 1.0 - 150e-6, 6e-4, 1e-4, -5e-4, 1.0 + 80e-6;
  return t;
}

std::vector<AccelPosition> noiseless_positions(const AccelTruth& t, double g, const std::vector<AxisUp>& os) {
  std::vector<AccelPosition> out;
  for (AxisUp o : os) {
    const Eigen::Vector3d u = up_in_body(o);
    out.push_back({std::string(to_string(o)), u, t.b + g * t.S * u, Eigen::Vector3d::Constant(1e-5), 50});
  }
  return out;
}

const std::vector<AxisUp> kSix = {AxisUp::PlusX, AxisUp::MinusX, AxisUp::PlusY,
                                  AxisUp::MinusY, AxisUp::PlusZ, AxisUp::MinusZ};

// Guards: the SPEC formulas by hand on round numbers: g = 9.8, f_x(+x) = 9.81,
// f_x(−x) = −9.79 → b_x = 0.01, K_x = 19.6/19.6 = 1; f_y(+x) = 0.0098, f_y(−x) = −0.0098
// → M_yx = 0.0196/19.6 = 1e-3.
TEST(AccelSixPosition, HandComputed) {
  std::vector<AccelPosition> pos;
  for (AxisUp o : kSix) {
    const Eigen::Vector3d u = up_in_body(o);
    Eigen::Vector3d f = 9.8 * u;
    if (o == AxisUp::PlusX) f = {9.81, 0.0098, 0.0};
    if (o == AxisUp::MinusX) f = {-9.79, -0.0098, 0.0};
    pos.push_back({std::string(to_string(o)), u, f, Eigen::Vector3d::Constant(1e-4), 10});
  }
  const LocalGravity g{9.8, 1e-4, true};
  const auto r = accel_six_position(pos, g);
  EXPECT_NEAR(r.bias_mps2[0].value, 0.01, 1e-15);
  EXPECT_NEAR(r.scale_factor[0].value, 1.0, 1e-15);
  EXPECT_NEAR(r.misalignment.yx.value, 1e-3, 1e-15);
  EXPECT_NEAR(r.misalignment.zx.value, 0.0, 1e-15);
  // Type A of b_x: two positions with c = ½ → √2·1e-4/2; of K_x: √2·1e-4/(2g).
  double a2 = 0.0;
  for (const auto& c : r.bias_mps2[0].budget.components())
    if (c.type == UncertaintyType::A) a2 += c.contribution() * c.contribution();
  EXPECT_NEAR(std::sqrt(a2), std::sqrt(2.0) * 1e-4 / 2, 1e-15);
  // Gravity enters K as −K/g·u_g.
  bool gravity = false;
  for (const auto& c : r.scale_factor[0].budget.components())
    if (c.name.find("gravity") != std::string::npos) {
      gravity = true;
      EXPECT_NEAR(c.contribution(), 1e-4 / 9.8, 1e-15);
    }
  EXPECT_TRUE(gravity);
}

// Guards: noiseless synthesis from the 12-parameter model is recovered exactly by
// the six-position formulas (S) and the fit (b and S), also from only four of the
// six directions; the six-position b is the ±i mean, which equals b here too.
TEST(AccelFit, RecoversModelExactly) {
  const AccelTruth t = example_truth();
  const double g = 9.79;
  const LocalGravity lg{g, 1e-5, true};
  const auto six = noiseless_positions(t, g, kSix);
  const auto r6 = accel_six_position(six, lg);
  const auto rf = accel_twelve_parameter_fit(six, lg);
  const auto r4 = accel_twelve_parameter_fit(
      noiseless_positions(t, g, {AxisUp::PlusX, AxisUp::MinusY, AxisUp::PlusY, AxisUp::MinusZ}), lg);
  for (const auto* r : {&r6, &rf, &r4}) {
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(r->bias_mps2[i].value, t.b[i], 1e-12);
      EXPECT_NEAR(r->scale_factor[i].value, t.S(i, i), 1e-13);
      for (int j = 0; j < 3; ++j)
        if (i != j) {
          EXPECT_NEAR(r->misalignment.at(i, j).value, t.S(i, j), 1e-13);
        }
    }
    for (const auto& res : r->residuals_mps2) EXPECT_LT(res.norm(), 1e-12);
  }
  EXPECT_EQ(r4.positions, 4);
}

// Guards: with noise, the fit's S equals the six-position S exactly (orthogonal
// design) and its bias is the mean over all six positions.
TEST(AccelFit, SixDirectionsMatchSixPositionFormulas) {
  const AccelTruth t = example_truth();
  const double g = 9.8;
  auto six = noiseless_positions(t, g, kSix);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> nd(0.0, 1e-3);
  for (auto& p : six)
    for (int i = 0; i < 3; ++i) p.mean_output_mps2[i] += nd(rng);
  const LocalGravity lg{g, 1e-5, true};
  const auto r6 = accel_six_position(six, lg);
  const auto rf = accel_twelve_parameter_fit(six, lg);
  for (int i = 0; i < 3; ++i) {
    double mean = 0.0;
    for (const auto& p : six) mean += p.mean_output_mps2[i] / 6.0;
    EXPECT_NEAR(rf.bias_mps2[i].value, mean, 1e-14);
    for (int j = 0; j < 3; ++j) {
      const double a = i == j ? r6.scale_factor[i].value : r6.misalignment.at(i, j).value;
      const double b = i == j ? rf.scale_factor[i].value : rf.misalignment.at(i, j).value;
      EXPECT_NEAR(a, b, 1e-14);
    }
  }
}

// Guards: refusals: six-position needs each direction once; the fit needs rank 4.
TEST(AccelFit, RefusesDegenerateSets) {
  const AccelTruth t = example_truth();
  const LocalGravity lg{9.8, 1e-5, true};
  auto five = noiseless_positions(t, 9.8, {AxisUp::PlusX, AxisUp::MinusX, AxisUp::PlusY, AxisUp::MinusY, AxisUp::PlusZ});
  EXPECT_THROW(accel_six_position(five, lg), std::invalid_argument);
  auto seven = noiseless_positions(t, 9.8, kSix);
  seven.push_back(seven.front());
  EXPECT_THROW(accel_six_position(seven, lg), std::invalid_argument);
  EXPECT_NO_THROW(accel_twelve_parameter_fit(seven, lg));
  auto planar = noiseless_positions(t, 9.8, {AxisUp::PlusX, AxisUp::MinusX, AxisUp::PlusY, AxisUp::MinusY});
  EXPECT_THROW(accel_twelve_parameter_fit(planar, lg), std::invalid_argument);
  auto three = noiseless_positions(t, 9.8, {AxisUp::PlusX, AxisUp::PlusY, AxisUp::PlusZ});
  EXPECT_THROW(accel_twelve_parameter_fit(three, lg), std::invalid_argument);
  auto bad = noiseless_positions(t, 9.8, kSix);
  bad[3].mean_output_mps2[1] = kNaN;
  EXPECT_THROW(accel_twelve_parameter_fit(bad, lg), std::invalid_argument);
  EXPECT_THROW(local_gravity(0.5, 0.0, 98.1), std::invalid_argument);
  const auto normal = local_gravity(deg_to_rad(45.0), 0.0, std::nullopt);
  EXPECT_FALSE(normal.measured);
  EXPECT_NEAR(normal.g_mps2, normal_gravity_mps2(deg_to_rad(45.0), 0.0), 1e-15);
  EXPECT_NEAR(normal.standard_uncertainty_mps2, 1e-3 / std::sqrt(3.0), 1e-15);
}

/// Monte Carlo of the accelerometer model: noise per sample, the true g within
/// the normal-gravity half-width, a tilt of every position within the fixture
/// half-width (two perpendicular directions, rectangular each).
void accel_monte_carlo(bool six_position_formulas, const std::vector<AxisUp>& orientations, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  TurntableUncertaintyModel um;
  um.fixture_half_width_rad = arcsec_to_rad(15.0);
  um.normal_gravity_half_width_mps2 = 5e-4;
  const AccelTruth t = example_truth();
  const double lat = deg_to_rad(31.0);
  const LocalGravity lg = local_gravity(lat, 20.0, std::nullopt, um);
  const int n = 50;
  std::normal_distribution<double> noise(0.0, 3e-3);
  std::vector<McStats> st(12);
  for (int trial = 0; trial < 1000; ++trial) {
    const double g_true = lg.g_mps2 + rect(rng, um.normal_gravity_half_width_mps2);
    std::vector<AccelPosition> pos;
    for (AxisUp o : orientations) {
      const Eigen::Vector3d u = up_in_body(o);
      const Eigen::Vector3d e1 = u.unitOrthogonal();
      const Eigen::Vector3d e2 = u.cross(e1);
      Eigen::Vector3d u_true = u + rect(rng, um.fixture_half_width_rad) * e1 + rect(rng, um.fixture_half_width_rad) * e2;
      u_true.normalize();
      const Eigen::Vector3d f_true = t.b + g_true * t.S * u_true;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d f(f_true[0] + noise(rng), f_true[1] + noise(rng), f_true[2] + noise(rng));
        sum += f;
        sum_sq += f.cwiseAbs2();
      }
      const Eigen::Vector3d mean = sum / n;
      const Eigen::Vector3d var = (sum_sq - n * mean.cwiseAbs2()) / (n - 1);
      pos.push_back({std::string(to_string(o)), u, mean, (var / n).cwiseSqrt(), n});
    }
    const AccelCalibration r =
        six_position_formulas ? accel_six_position(pos, lg, um) : accel_twelve_parameter_fit(pos, lg, um);
    for (int i = 0; i < 3; ++i) {
      st[4 * i].add(r.bias_mps2[i].value - t.b[i], r.bias_mps2[i].standard_uncertainty(),
                    r.bias_mps2[i].expanded_uncertainty());
      for (int j = 0; j < 3; ++j) {
        const Estimate& e = i == j ? r.scale_factor[i] : r.misalignment.at(i, j);
        st[4 * i + 1 + j].add(e.value - t.S(i, j), e.standard_uncertainty(), e.expanded_uncertainty());
        if (trial == 0) expect_mixed_budget(e.budget, "S_" + std::to_string(i) + std::to_string(j));
      }
    }
  }
  const char* names[4] = {"b", "S_.x", "S_.y", "S_.z"};
  for (int i = 0; i < 3; ++i)
    for (int p = 0; p < 4; ++p) expect_mc_agrees(st[4 * i + p], std::string(names[p]) + " axis " + std::to_string(i));
}

// Guards: the six-position budgets (all 12 results) against the Monte Carlo.
TEST(AccelSixPosition, MonteCarloAgreesWithBudget) { accel_monte_carlo(true, kSix, 7205); }

// Guards: the 12-parameter fit's budgets against the Monte Carlo, on a set of eight
// positions (the six plus +x and +z repeated), where the weights are not the
// six-position ones.
TEST(AccelFit, MonteCarloAgreesWithBudget) {
  std::vector<AxisUp> eight = kSix;
  eight.push_back(AxisUp::PlusX);
  eight.push_back(AxisUp::PlusZ);
  accel_monte_carlo(false, eight, 7206);
}

}  // namespace
}  // namespace navcal::core
