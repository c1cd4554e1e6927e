// Gyro scale factor by least squares (SPEC §7.2.2): a case computed by hand,
// the uncertainty budget's parts, refusals, and a coverage simulation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "navcal/core/scale_factor.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {
namespace {

// Rates of ±1 and ±2 rad/s (all above 10 °/s, so a_j = 5e-5 for each).
// Worked by hand:
//   ΣΩ = 0, S_xx = 10, S_xy = 3.996 + 0.999 + 1.003 + 4.012 = 10.010
//   K = 1.001, F̄ = 0.012/4 = 0.003 → F₀ = 0.003
//   residuals +0.001, −0.001, −0.001, +0.001 → s_res = √(4e-6/2) = 1.41421e-3
//   nonlinearity = 0.001 / 2.006 = 498.504 ppm
//   K₊ (Ω = 1, 2) = 1.003, K₋ (Ω = −2, −1) = 0.999 → asymmetry = 0.004/1.001 = 3996.004 ppm
//   u_A(K) = s_res/√S_xx = 4.47214e-4 (ν = 2)
//   u_B(K) = K·Σ(Ω_j²/S_xx)·5e-5/√3 = 1.001·5e-5/√3 = 2.88964e-5
ScaleFactorEstimator hand_case() {
  ScaleFactorEstimator est;
  const double omega[] = {-2.0, -1.0, 1.0, 2.0};
  const double out[] = {-1.998, -0.999, 1.003, 2.006};
  for (int j = 0; j < 4; ++j) est.add({omega[j], out[j], 0.0, 0});
  return est;
}

// Guards: the slope, intercept, (K−1) in ppm, nonlinearity and asymmetry
// formulas of SPEC §7.2.2 against the hand computation.
TEST(ScaleFactor, HandComputedCase) {
  const ScaleFactorResult r = hand_case().fit();
  EXPECT_NEAR(r.K, 1.001, 1e-12);
  EXPECT_NEAR(r.bias_radps, 0.003, 1e-12);
  EXPECT_NEAR(r.K_error_ppm, 1000.0, 1e-6);
  EXPECT_NEAR(r.residual_std_radps, std::sqrt(2e-6), 1e-12);
  ASSERT_EQ(r.residuals_radps.size(), 4u);
  EXPECT_NEAR(r.residuals_radps[0], 0.001, 1e-12);
  EXPECT_NEAR(r.residuals_radps[1], -0.001, 1e-12);
  EXPECT_NEAR(r.residuals_radps[2], -0.001, 1e-12);
  EXPECT_NEAR(r.residuals_radps[3], 0.001, 1e-12);
  EXPECT_NEAR(r.nonlinearity_ppm, 0.001 / 2.006 * 1e6, 1e-6);
  EXPECT_NEAR(r.asymmetry_ppm, 0.004 / 1.001 * 1e6, 1e-6);
}

// Guards: K's budget has the fit's Type A (ν = M − 2) and the table's Type B,
// combined by root sum of squares with k = t₉₅(ν_eff).
TEST(ScaleFactor, HandComputedBudgetOfK) {
  const ScaleFactorResult r = hand_case().fit();
  const auto& comps = r.K_budget.components();
  ASSERT_EQ(comps.size(), 2u);
  EXPECT_EQ(comps[0].type, UncertaintyType::A);
  EXPECT_NEAR(comps[0].contribution(), std::sqrt(2e-6) / std::sqrt(10.0), 1e-12);
  EXPECT_DOUBLE_EQ(comps[0].degrees_of_freedom, 2.0);
  EXPECT_EQ(comps[1].type, UncertaintyType::B);
  EXPECT_EQ(comps[1].distribution, Distribution::Rectangular);
  EXPECT_NEAR(comps[1].contribution(), 1.001 * 5e-5 / std::sqrt(3.0), 1e-12);

  const double uA = std::sqrt(2e-6 / 10.0);
  const double uB = 1.001 * 5e-5 / std::sqrt(3.0);
  const double uc = std::hypot(uA, uB);
  EXPECT_NEAR(r.K_budget.combined_standard_uncertainty(), uc, 1e-12);
  const double nu = std::pow(uc, 4) / (std::pow(uA, 4) / 2.0);
  EXPECT_NEAR(r.K_budget.effective_degrees_of_freedom(), nu, 1e-9);
  EXPECT_NEAR(r.K_budget.coverage_factor(), student_t95(nu), 1e-12);
  EXPECT_GT(r.K_budget.coverage_factor(), 4.0);  // ν ≈ 2: far from k = 2
}

// Guards: the Type B of K scales with the table's rate band: below 10 °/s the
// relative accuracy is 1e-3 (SPEC §6.3.1.2 c), twenty times worse.
TEST(ScaleFactor, TypeBFollowsRateBands) {
  ScaleFactorEstimator slow;
  for (double dps : {-5.0, -2.0, 2.0, 5.0}) slow.add({dps_to_radps(dps), dps_to_radps(dps), 0.0, 0});
  const auto r = slow.fit();
  ASSERT_EQ(r.K_budget.components().size(), 2u);
  EXPECT_NEAR(r.K_budget.components()[1].contribution(), 1e-3 / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(r.K_error_ppm, 0.0, 1e-6);
  EXPECT_NEAR(r.nonlinearity_ppm, 0.0, 1e-6);
  EXPECT_NEAR(r.asymmetry_ppm, 0.0, 1e-6);
  // A perfect line: Type A is 0 and u_c is the table's alone.
  EXPECT_NEAR(r.K_budget.combined_standard_uncertainty(), 1e-3 / std::sqrt(3.0), 1e-12);
}

// Guards: asymmetry is absent (NaN), not 0, when only one sign of rate was used.
TEST(ScaleFactor, AsymmetryNeedsBothSigns) {
  ScaleFactorEstimator est;
  for (double w : {0.5, 1.0, 2.0}) est.add({w, 1.0002 * w + 0.001, 0.0, 0});
  const auto r = est.fit();
  EXPECT_NEAR(r.K, 1.0002, 1e-12);
  EXPECT_TRUE(std::isnan(r.asymmetry_ppm));
  EXPECT_TRUE(r.asymmetry_budget.components().empty());
}

// Guards: refusals name the problem instead of returning NaN.
TEST(ScaleFactor, RefusesBadInput) {
  ScaleFactorEstimator two;
  two.add({1.0, 1.0, 0.0, 0});
  two.add({-1.0, -1.0, 0.0, 0});
  try {
    two.fit();
    FAIL() << "two points accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at least 3"), std::string::npos) << e.what();
  }
  ScaleFactorEstimator same;
  for (int i = 0; i < 4; ++i) same.add({1.0, 1.0 + 1e-3 * i, 0.0, 0});
  EXPECT_THROW(same.fit(), std::invalid_argument);
  ScaleFactorEstimator nan;
  nan.add({1.0, 1.0, 0.0, 0});
  nan.add({2.0, std::numeric_limits<double>::quiet_NaN(), 0.0, 0});
  nan.add({3.0, 3.0, 0.0, 0});
  try {
    nan.fit();
    FAIL() << "NaN accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("index 1"), std::string::npos) << e.what();
  }
  ScaleFactorEstimator dead;
  for (double w : {-1.0, 1.0, 2.0}) dead.add({w, 0.0, 0.0, 0});
  EXPECT_THROW(dead.fit(), std::invalid_argument);
}

// Guards: the stated U of K covers the true K in about 95 % of simulated
// measurements (noise-dominated, so Type A with ν = M − 2 carries the coverage).
TEST(ScaleFactor, ExpandedUncertaintyCoversTruth) {
  std::mt19937_64 rng(20261215);
  const double K_true = 1.0 + 150e-6;
  const double bias = dps_to_radps(0.5 / 3600.0);
  const std::vector<double> rates_dps = {5, 10, 20, 50, 100, 200};
  std::normal_distribution<double> noise(0.0, dps_to_radps(0.02));
  const int trials = 2000;
  int covered = 0;
  for (int t = 0; t < trials; ++t) {
    ScaleFactorEstimator est;
    for (double dps : rates_dps) {
      for (double s : {1.0, -1.0}) {
        const double w = dps_to_radps(s * dps);
        est.add({w, K_true * w + bias + noise(rng), 0.0, 0});
      }
    }
    const auto r = est.fit();
    if (std::abs(r.K - K_true) <= r.K_budget.expanded_uncertainty()) ++covered;
  }
  const double coverage = static_cast<double>(covered) / trials;
  // Binomial standard deviation at 95 % over 2000 trials is 0.5 %; the Type B
  // share makes the stated U slightly wider than the Type A alone.
  EXPECT_GT(coverage, 0.93);
  EXPECT_LT(coverage, 0.985);
}

}  // namespace
}  // namespace navcal::core
