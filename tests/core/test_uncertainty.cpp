// GUM / JJF 1059.1 budgets, Student t, rounding, and a JJF 1059.2 Monte Carlo check.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "navcal/core/uncertainty.hpp"

namespace navcal::core {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Guards: the t quantile against the printed tables (GUM Table G.2, 6 figures)
// and, tighter, against values from mpmath (betainc, 40 digits).
TEST(StudentT95, MatchesTables) {
  EXPECT_NEAR(student_t95(1), 12.7062, 5e-5);
  EXPECT_NEAR(student_t95(2), 4.30265, 5e-6);
  EXPECT_NEAR(student_t95(3), 3.18245, 5e-6);
  EXPECT_NEAR(student_t95(5), 2.57058, 5e-6);
  EXPECT_NEAR(student_t95(10), 2.22814, 5e-6);
  EXPECT_NEAR(student_t95(30), 2.04227, 5e-6);
  EXPECT_NEAR(student_t95(100), 1.98397, 5e-6);
  EXPECT_NEAR(student_t95(kInf), 1.959964, 5e-7);
  // mpmath references
  EXPECT_NEAR(student_t95(1), 12.7062047361747, 1e-10);
  EXPECT_NEAR(student_t95(2), 4.302652729749464, 1e-11);
  EXPECT_NEAR(student_t95(10), 2.228138851986275, 1e-11);
  EXPECT_NEAR(student_t95(1000), 1.962339080826408, 1e-11);
  EXPECT_NEAR(student_t95(1e6), 1.959966356814107, 1e-11);
}

// Guards: fractional ν (Welch–Satterthwaite gives them) is computed, not
// truncated or interpolated: values against mpmath and monotonic in ν.
TEST(StudentT95, FractionalDegreesOfFreedom) {
  EXPECT_NEAR(student_t95(2.5), 3.574654842003683, 1e-10);
  EXPECT_GT(student_t95(2.5), student_t95(3));
  EXPECT_LT(student_t95(2.5), student_t95(2));
  EXPECT_NEAR(student_t95(1.5), 6.016663104427932, 1e-9);
  EXPECT_NEAR(student_t95(0.5), 164.5576734804885, 1e-7);
  EXPECT_NEAR(student_t95(0.1) / 1682362288745.028, 1.0, 1e-9);
  EXPECT_NEAR(student_t95(29.5), 2.043724966772123, 1e-11);
  double prev = student_t95(0.3);
  for (double nu = 0.35; nu < 200; nu *= 1.07) {
    const double t = student_t95(nu);
    EXPECT_LT(t, prev) << nu;
    prev = t;
  }
  // Continuity across the switch from the root search to the large-ν expansion
  // at ν = 2000: just below it the search agrees with the expansion, which is
  // accurate to ~2·ν⁻⁴ there (A&S 26.7.5, written out independently here).
  {
    const double z = 1.959963984540054, z2 = z * z;
    const double g1 = (z2 + 1.0) * z / 4.0, g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0,
                 g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
    for (double nu : {1999.0, 2001.0}) EXPECT_NEAR(student_t95(nu), z + g1 / nu + g2 / (nu * nu) + g3 / (nu * nu * nu), 5e-12) << nu;
  }
  EXPECT_GT(student_t95(1e12), 1.959963984540054);
}

// Guards: ν ≤ 0 and NaN are errors, not a silent k.
TEST(StudentT95, RejectsNonPositive) {
  EXPECT_THROW(student_t95(0.0), std::invalid_argument);
  EXPECT_THROW(student_t95(-1.0), std::invalid_argument);
  EXPECT_THROW(student_t95(kNaN), std::invalid_argument);
}

// Guards: the Type B conversions a/√3, δ/(2√3), U/k and the Type A helper.
TEST(UncertaintyComponents, Helpers) {
  const auto r = type_b_rectangular("table", 3.0, 2.0);
  EXPECT_NEAR(r.standard_uncertainty, std::sqrt(3.0), 1e-15);
  EXPECT_EQ(r.type, UncertaintyType::B);
  EXPECT_EQ(r.distribution, Distribution::Rectangular);
  EXPECT_TRUE(std::isinf(r.degrees_of_freedom));
  EXPECT_NEAR(r.contribution(), 2.0 * std::sqrt(3.0), 1e-15);
  const auto res = type_b_resolution("display", 0.01);
  EXPECT_NEAR(res.standard_uncertainty, 0.01 / (2.0 * std::sqrt(3.0)), 1e-17);
  EXPECT_EQ(res.distribution, Distribution::Resolution);
  const auto cert = type_b_from_certificate("reference", 0.6, 2.0, -1.5);
  EXPECT_DOUBLE_EQ(cert.standard_uncertainty, 0.3);
  EXPECT_DOUBLE_EQ(cert.contribution(), 0.45);  // |c|·u with a negative sensitivity
  const auto a = type_a("repeats", 0.2, 2.0);
  EXPECT_EQ(a.type, UncertaintyType::A);
  EXPECT_DOUBLE_EQ(a.degrees_of_freedom, 2.0);
  EXPECT_DOUBLE_EQ(a.standard_uncertainty, 0.2);
}

// Guards: negative / non-finite inputs throw, and the message names the component.
TEST(UncertaintyComponents, RejectBadInputNamingTheComponent) {
  auto expect_named = [](auto&& make) {
    try {
      make();
      FAIL() << "no exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("lever arm"), std::string::npos) << e.what();
    }
  };
  expect_named([] { type_b_rectangular("lever arm", -1.0); });
  expect_named([] { type_b_rectangular("lever arm", kNaN); });
  expect_named([] { type_b_rectangular("lever arm", kInf); });
  expect_named([] { type_b_rectangular("lever arm", 1.0, kNaN); });
  expect_named([] { type_b_resolution("lever arm", -0.1); });
  expect_named([] { type_b_from_certificate("lever arm", 1.0, 0.0); });
  expect_named([] { type_b_from_certificate("lever arm", -1.0, 2.0); });
  expect_named([] { type_a("lever arm", 0.1, 0.0); });
  expect_named([] { type_a("lever arm", 0.1, kInf); });
  expect_named([] { type_a("lever arm", -0.1, 3.0); });
  expect_named([] {
    UncertaintyBudget b;
    b.add(UncertaintyComponent{"lever arm", UncertaintyType::A, Distribution::Normal, 0.1, 1.0, -2.0});
  });
  expect_named([] {
    UncertaintyBudget b({UncertaintyComponent{"lever arm", UncertaintyType::B, Distribution::Normal, kNaN}});
  });
}

// Guards: u_c, ν_eff (Welch–Satterthwaite) and k = t₉₅(ν_eff) on a hand-computed case.
//   u1 = 0.3 (ν = 2), u2 = 0.4 (ν = 3), u3 = 0.2 (ν = ∞), c = 1, −1, 1
//   u_c² = 0.09 + 0.16 + 0.04 = 0.29,  u_c = 0.538516
//   ν_eff = 0.29² / (0.3⁴/2 + 0.4⁴/3) = 0.0841 / 0.0125833… = 6.683444
//   k = t₉₅(6.683444) = 2.387519 (mpmath),  U = 1.285716
TEST(UncertaintyBudget, WelchSatterthwaiteHandComputed) {
  UncertaintyBudget b;
  b.add(type_a("repeatability", 0.3, 2.0));
  b.add(type_a("reproducibility", 0.4, 3.0, -1.0));
  b.add(UncertaintyComponent{"reference", UncertaintyType::B, Distribution::Normal, 0.2});
  EXPECT_NEAR(b.combined_standard_uncertainty(), std::sqrt(0.29), 1e-15);
  EXPECT_NEAR(b.effective_degrees_of_freedom(), 6.683443708609272, 1e-12);
  EXPECT_NEAR(b.coverage_factor(), 2.387518964072503, 1e-9);
  EXPECT_NEAR(b.expanded_uncertainty(), 2.387518964072503 * std::sqrt(0.29), 1e-9);

  UncertaintyBudget fixed(b.components(), CoveragePolicy::Fixed2);
  EXPECT_DOUBLE_EQ(fixed.coverage_factor(), 2.0);
  EXPECT_DOUBLE_EQ(fixed.expanded_uncertainty(), 2.0 * std::sqrt(0.29));
}

// Guards: ν_eff edge cases — all Type B → ∞ and k = 2; a single Type A component
// gives ν_eff = ν; ν_eff ≥ 30 uses k = 2; zero contributions drop out; an empty
// budget is 0 with k = 2; tiny magnitudes do not underflow the fourth powers.
TEST(UncertaintyBudget, EdgeCases) {
  UncertaintyBudget all_b({type_b_rectangular("a", 1.0), type_b_resolution("b", 0.5)});
  EXPECT_TRUE(std::isinf(all_b.effective_degrees_of_freedom()));
  EXPECT_DOUBLE_EQ(all_b.coverage_factor(), 2.0);
  EXPECT_NEAR(all_b.combined_standard_uncertainty(), std::sqrt(1.0 / 3.0 + 0.25 / 12.0), 1e-15);

  UncertaintyBudget single({type_a("s", 2.0, 4.0)});
  EXPECT_NEAR(single.effective_degrees_of_freedom(), 4.0, 1e-12);
  EXPECT_NEAR(single.coverage_factor(), 2.776445105, 1e-8);

  UncertaintyBudget many({type_a("s", 1.0, 40.0)});
  EXPECT_DOUBLE_EQ(many.coverage_factor(), 2.0);

  UncertaintyBudget zero_a({type_a("unused", 0.0, 1.0), type_b_rectangular("b", 1.0)});
  EXPECT_TRUE(std::isinf(zero_a.effective_degrees_of_freedom()));

  UncertaintyBudget empty;
  EXPECT_DOUBLE_EQ(empty.combined_standard_uncertainty(), 0.0);
  EXPECT_DOUBLE_EQ(empty.expanded_uncertainty(), 0.0);

  UncertaintyBudget tiny({type_a("x", 1e-90, 3.0), type_a("y", 1e-90, 3.0)});
  EXPECT_NEAR(tiny.combined_standard_uncertainty() / 1e-90, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(tiny.effective_degrees_of_freedom(), 6.0, 1e-9);
}

// Guards: report rounding — U to two significant digits half up, value to the same place.
TEST(RoundForReport, Examples) {
  auto r = round_for_report(1.23456, 0.012345);
  EXPECT_DOUBLE_EQ(r.U, 0.012);
  EXPECT_DOUBLE_EQ(r.value, 1.235);
  EXPECT_EQ(r.decimals, 3);

  r = round_for_report(1.23456, 0.0996);  // carry: 0.0996 → 0.10, two decimals
  EXPECT_DOUBLE_EQ(r.U, 0.10);
  EXPECT_EQ(r.decimals, 2);
  EXPECT_DOUBLE_EQ(r.value, 1.23);

  r = round_for_report(56789.0, 1234.0);  // hundreds
  EXPECT_DOUBLE_EQ(r.U, 1200.0);
  EXPECT_EQ(r.decimals, -2);
  EXPECT_DOUBLE_EQ(r.value, 56800.0);

  r = round_for_report(2.0, 0.0125);  // half up on the decimal form (binary 0.01249999…)
  EXPECT_DOUBLE_EQ(r.U, 0.013);
  r = round_for_report(-1.2345, 0.011);  // value half away from zero
  EXPECT_DOUBLE_EQ(r.value, -1.235);
  r = round_for_report(0.0004, 0.012);  // value below half the place (0.0005) → 0
  EXPECT_DOUBLE_EQ(r.value, 0.0);
  EXPECT_FALSE(std::signbit(round_for_report(-0.0004, 0.012).value));
  r = round_for_report(0.996, 0.0996);  // value carries too
  EXPECT_DOUBLE_EQ(r.value, 1.00);
  r = round_for_report(12.3456, 9.96);  // 9.96 → 10
  EXPECT_DOUBLE_EQ(r.U, 10.0);
  EXPECT_EQ(r.decimals, 0);
  EXPECT_DOUBLE_EQ(r.value, 12.0);
  r = round_for_report(3.14159, 0.0123, 1);
  EXPECT_DOUBLE_EQ(r.U, 0.01);
  EXPECT_DOUBLE_EQ(r.value, 3.14);
  r = round_for_report(100.0, 25.0);  // exactly two digits: unchanged
  EXPECT_DOUBLE_EQ(r.U, 25.0);
  EXPECT_EQ(r.decimals, 0);
}

// Guards: the documented special cases — U = 0 leaves the value as is with the
// decimals needed to print it; NaN passes through; negative U / bad digits throw.
TEST(RoundForReport, SpecialCases) {
  auto r = round_for_report(1.2345, 0.0);
  EXPECT_DOUBLE_EQ(r.value, 1.2345);
  EXPECT_DOUBLE_EQ(r.U, 0.0);
  EXPECT_EQ(r.decimals, 4);
  r = round_for_report(kNaN, kNaN);
  EXPECT_TRUE(std::isnan(r.value));
  EXPECT_TRUE(std::isnan(r.U));
  r = round_for_report(kNaN, 0.0123);
  EXPECT_TRUE(std::isnan(r.value));
  EXPECT_DOUBLE_EQ(r.U, 0.012);
  EXPECT_THROW(round_for_report(1.0, -0.1), std::invalid_argument);
  EXPECT_THROW(round_for_report(1.0, kInf), std::invalid_argument);
  EXPECT_THROW(round_for_report(1.0, 0.1, 0), std::invalid_argument);
}

// Guards (JJF 1059.2 validation of the GUM framework): for y = Σ c_i x_i with normal
// and rectangular inputs, propagate 10⁶ draws and compare with the GUM budget:
//  - MC standard deviation vs u_c within 1 %;
//  - GUM interval y ± t₉₅(ν_eff)·u_c vs the probabilistically symmetric 95 % MC
//    interval, endpoints within δ = 0.005 (half a unit in the second significant
//    digit of u_c = 0.67, JJF 1059.2 §8 / GUM-S1 §8.2).
TEST(UncertaintyBudget, MonteCarloValidation) {
  const double c1 = 2.0, c2 = -1.0, c3 = 0.5;
  const double u1 = 0.3, a2 = 0.5, u3 = 0.2;
  UncertaintyBudget b({UncertaintyComponent{"x1 normal", UncertaintyType::B, Distribution::Normal, u1, c1},
                       type_b_rectangular("x2 rectangular", a2, c2),
                       UncertaintyComponent{"x3 normal", UncertaintyType::B, Distribution::Normal, u3, c3}});
  const double uc = b.combined_standard_uncertainty();
  EXPECT_NEAR(uc, std::sqrt(0.36 + 0.25 / 3.0 + 0.01), 1e-12);

  std::mt19937_64 rng(10591);
  std::normal_distribution<double> n1(0.0, u1), n3(0.0, u3);
  std::uniform_real_distribution<double> r2(-a2, a2);
  const int N = 1'000'000;
  std::vector<double> y(N);
  double sum = 0.0, sum_sq = 0.0;
  for (int k = 0; k < N; ++k) {
    y[k] = c1 * n1(rng) + c2 * r2(rng) + c3 * n3(rng);
    sum += y[k];
    sum_sq += y[k] * y[k];
  }
  const double mean = sum / N;
  const double sd = std::sqrt((sum_sq - N * mean * mean) / (N - 1));
  EXPECT_NEAR(sd / uc, 1.0, 0.01);
  std::sort(y.begin(), y.end());
  const double lo = y[static_cast<std::size_t>(0.025 * N)];
  const double hi = y[static_cast<std::size_t>(0.975 * N)];
  const double k95 = student_t95(b.effective_degrees_of_freedom());
  EXPECT_NEAR(-k95 * uc, lo, 0.005);
  EXPECT_NEAR(k95 * uc, hi, 0.005);
  // The reported U (k = 2 for ν_eff = ∞) contains the MC interval.
  EXPECT_GE(b.expanded_uncertainty(), std::max(-lo, hi));
}

}  // namespace
}  // namespace navcal::core
