// Allan deviation (NIST SP 1065), its confidence intervals and noise terms, and
// the bias stability with its uncertainty budget (JJF 1059.2 Monte Carlo check).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/allan.hpp"

namespace navcal::core {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Overlapping Allan deviation straight from the definition (SP 1065 eq. 11
/// written with m-sample averages ȳ): O(N·m), no cumulative sums.
double naive_oadev(const std::vector<double>& y, std::size_t m) {
  const std::size_t M = y.size();
  std::vector<double> avg(M - m + 1);
  for (std::size_t k = 0; k + m <= M; ++k) {
    double s = 0.0;
    for (std::size_t j = 0; j < m; ++j) s += y[k + j];
    avg[k] = s / static_cast<double>(m);
  }
  double ss = 0.0;
  std::size_t terms = 0;
  for (std::size_t i = 0; i + 2 * m <= M; ++i, ++terms) {
    const double d = avg[i + m] - avg[i];
    ss += d * d;
  }
  return std::sqrt(ss / (2.0 * static_cast<double>(terms)));
}

std::vector<double> white_noise(std::size_t n, double sigma, unsigned seed, double offset = 0.0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd(0.0, sigma);
  std::vector<double> y(n);
  for (auto& v : y) v = offset + nd(rng);
  return y;
}

// Guards: the hand-computed case of the definition (5 samples, m = 1 and 2).
TEST(AllanDeviation, HandCase) {
  const std::vector<double> y{1, 3, 2, 5, 4};
  AllanOptions o;
  o.spacing = AllanTauSpacing::All;
  const AllanResult r = allan_deviation(y, 0.5, o);
  ASSERT_EQ(r.points.size(), 2u);  // m_max = (5 − 1)/2
  // m = 1: differences 2, −1, 3, −1 → σ² = 15/(2·4)
  EXPECT_NEAR(r.points[0].adev, std::sqrt(15.0 / 8.0), 1e-14);
  EXPECT_DOUBLE_EQ(r.points[0].tau_s, 0.5);
  EXPECT_EQ(r.points[0].terms, 4u);
  // m = 2: averages 2, 2.5, 3.5, 4.5 → differences 1.5, 2 → σ² = 6.25/4
  EXPECT_NEAR(r.points[1].adev, 1.25, 1e-14);
  EXPECT_DOUBLE_EQ(r.points[1].tau_s, 1.0);
  EXPECT_DOUBLE_EQ(r.mean, 3.0);
}

// Guards: the cumulative-sum, blocked kernel gives the definition's numbers at
// every τ (1e-9 relative), also with a large offset (mean removal) and block
// sizes that do not divide the record.
TEST(AllanDeviation, MatchesNaiveDefinitionAtEveryTau) {
  for (std::size_t n : {7u, 64u, 1001u}) {
    const std::vector<double> y = white_noise(n, 2.0, static_cast<unsigned>(17 + n), 1000.0);
    AllanOptions o;
    o.spacing = AllanTauSpacing::All;
    o.block_samples = 64;
    const AllanResult r = allan_deviation(y, 0.01, o);
    ASSERT_EQ(r.points.size(), (n - 1) / 2);
    for (const auto& p : r.points) {
      const double ref = naive_oadev(y, p.averaging_factor);
      EXPECT_NEAR(p.adev, ref, 1e-9 * ref) << "n=" << n << " m=" << p.averaging_factor;
    }
  }
}

// Guards: the tau grids (octave, 1-2-5 decade, explicit) and that every grid
// computes the same values.
TEST(AllanDeviation, TauSpacings) {
  const std::vector<double> y = white_noise(1000, 1.0, 3);
  const AllanResult oct = allan_deviation(y, 0.1);
  std::vector<std::size_t> ms;
  for (const auto& p : oct.points) ms.push_back(p.averaging_factor);
  EXPECT_EQ(ms, (std::vector<std::size_t>{1, 2, 4, 8, 16, 32, 64, 128, 256}));
  AllanOptions d;
  d.spacing = AllanTauSpacing::Decade;
  const AllanResult dec = allan_deviation(y, 0.1, d);
  ms.clear();
  for (const auto& p : dec.points) ms.push_back(p.averaging_factor);
  EXPECT_EQ(ms, (std::vector<std::size_t>{1, 2, 5, 10, 20, 50, 100, 200}));
  AllanOptions e;
  e.averaging_factors = {100, 3, 3, 7};
  const AllanResult ex = allan_deviation(y, 0.1, e);
  ASSERT_EQ(ex.points.size(), 3u);
  EXPECT_EQ(ex.points[0].averaging_factor, 3u);
  EXPECT_NEAR(ex.points[2].adev, dec.points[6].adev, 1e-15);  // m = 100 both ways
  EXPECT_NEAR(ex.points[1].adev, naive_oadev(y, 7), 1e-12);
}

// Guards: white rate noise of known density gives the ARW back, inside its CI,
// and the curve has the −1/2 slope with white-FM degrees of freedom.
TEST(AllanDeviation, WhiteNoiseRecoversAngleRandomWalk) {
  const double tau0 = 0.01, sigma = 0.01;  // rad/s per sample at 100 Hz
  const double N_true = sigma * std::sqrt(tau0);  // rad/√s
  const std::vector<double> y = white_noise(1u << 18, sigma, 42);
  AllanOptions o;
  o.confidence = 0.95;
  const AllanResult r = allan_deviation(y, tau0, o);
  ASSERT_TRUE(r.angle_random_walk.found);
  EXPECT_NEAR(r.angle_random_walk.value, N_true, 0.01 * N_true);
  EXPECT_LE(r.angle_random_walk.low, N_true);
  EXPECT_GE(r.angle_random_walk.high, N_true);
  EXPECT_GE(r.angle_random_walk.points, 8u);
  EXPECT_NEAR(r.points[0].local_slope, -0.5, 0.02);
  EXPECT_EQ(r.points[0].noise, AllanNoise::WhiteFM);
  EXPECT_FALSE(r.rate_random_walk.found && r.rate_random_walk.tau_min_s < 10.0);
  // Every point's interval brackets its estimate.
  for (const auto& p : r.points) {
    EXPECT_LE(p.adev_low, p.adev);
    EXPECT_GE(p.adev_high, p.adev);
  }
}

// Guards: a random walk of the rate gives the RRW back (σ = K·√(τ/3)), inside its CI.
TEST(AllanDeviation, RandomWalkRecoversRateRandomWalk) {
  const double tau0 = 0.01, K = 1e-4;  // rad/s^(3/2)
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd(0.0, K * std::sqrt(tau0));
  std::vector<double> y(1u << 18);
  double w = 0.0;
  for (auto& v : y) v = (w += nd(rng));
  AllanOptions o;
  o.confidence = 0.95;
  const AllanResult r = allan_deviation(y, tau0, o);
  ASSERT_TRUE(r.rate_random_walk.found);
  EXPECT_NEAR(r.rate_random_walk.value, K, 0.1 * K);
  EXPECT_LE(r.rate_random_walk.low, K);
  EXPECT_GE(r.rate_random_walk.high, K);
  EXPECT_FALSE(r.angle_random_walk.found);
  EXPECT_EQ(r.points[4].noise, AllanNoise::RandomWalkFM);
}

// Guards: the bias instability is the curve's minimum / 0.664 and is "found"
// only for an interior minimum (white + random-walk rate has one).
TEST(AllanDeviation, BiasInstabilityAtInteriorMinimum) {
  const double tau0 = 0.01;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::vector<double> y(1u << 17);
  double w = 0.0;
  for (auto& v : y) {
    w += 2e-5 * nd(rng);
    v = w + 1e-3 * nd(rng);
  }
  const AllanResult r = allan_deviation(y, tau0);
  ASSERT_TRUE(r.bias_instability.found);
  double mn = 1e300, tau_mn = 0;
  for (const auto& p : r.points)
    if (p.adev < mn) {
      mn = p.adev;
      tau_mn = p.tau_s;
    }
  EXPECT_NEAR(r.bias_instability.value, mn / 0.66428, 1e-4 * mn);
  EXPECT_DOUBLE_EQ(r.bias_instability_tau_s, tau_mn);
  EXPECT_GT(tau_mn, r.points.front().tau_s);
  EXPECT_LT(tau_mn, r.points.back().tau_s);
  // Pure white noise: the minimum sits at the last τ, not a resolved flat region.
  const AllanResult wr = allan_deviation(white_noise(4096, 1.0, 5), tau0);
  EXPECT_FALSE(wr.bias_instability.found);
}

// Guards: the confidence intervals cover the true deviation at their nominal
// level (95 % and 68.3 %) over repeated white-noise records.
TEST(AllanDeviation, ConfidenceIntervalCoverage) {
  const int trials = 400;
  const double sigma = 1.0;
  for (double level : {0.95, 0.683}) {
    for (AllanNoise noise : {AllanNoise::WhiteFM, AllanNoise::Auto}) {
      int cover8 = 0, cover64 = 0;
      AllanOptions o;
      o.confidence = level;
      o.noise = noise;
      o.averaging_factors = {8, 64};
      for (int t = 0; t < trials; ++t) {
        const AllanResult r = allan_deviation(white_noise(2048, sigma, 1000 + t), 1.0, o);
        const double true8 = sigma / std::sqrt(8.0), true64 = sigma / std::sqrt(64.0);
        cover8 += r.points[0].adev_low <= true8 && true8 <= r.points[0].adev_high;
        cover64 += r.points[1].adev_low <= true64 && true64 <= r.points[1].adev_high;
      }
      const double tol = 3.0 * std::sqrt(level * (1 - level) / trials) + 0.01;
      EXPECT_NEAR(cover8 / double(trials), level, tol) << "m=8 level " << level;
      EXPECT_NEAR(cover64 / double(trials), level, tol + 0.02) << "m=64 level " << level;
    }
  }
}

// Guards: the χ² quantile against tables and exact forms, for small, fractional
// and very large ν (the Allan edf at m = 1 of a 7 M record is ≈ 5e6).
TEST(ChiSquared, Quantiles) {
  EXPECT_NEAR(chi_squared_quantile(0.975, 1), 5.023886187, 1e-8);
  EXPECT_NEAR(chi_squared_quantile(0.025, 1), 9.820691171e-4, 1e-12);
  EXPECT_NEAR(chi_squared_quantile(0.975, 10), 20.48317735, 1e-7);
  EXPECT_NEAR(chi_squared_quantile(0.025, 10), 3.246972780, 1e-8);
  EXPECT_NEAR(chi_squared_quantile(0.95, 2), 5.991464547, 1e-8);
  // mpmath (gammainc, 30 digits)
  EXPECT_NEAR(chi_squared_quantile(0.5, 100), 99.33412923598846, 1e-10);
  EXPECT_NEAR(chi_squared_quantile(0.99, 1000), 1106.968994352217, 1e-9);
  EXPECT_NEAR(chi_squared_quantile(0.975, 10), 20.48317735080739, 1e-11);
  // ν = 2 is the exponential distribution: q = −2 ln(1 − p) (the relative
  // tolerance allows for the conditioning of 1 − p near p = 1).
  for (double p : {1e-6, 0.1, 0.5, 0.9, 0.999999})
    EXPECT_NEAR(chi_squared_quantile(p, 2), -2 * std::log1p(-p), 1e-10 * (-2 * std::log1p(-p)));
  for (double nu : {0.3, 1.0, 3.7, 57.5, 1e4, 5e6})
    for (double p : {0.0005, 0.025, 0.1585, 0.5, 0.8415, 0.975, 0.9995}) {
      const double x = chi_squared_quantile(p, nu);
      EXPECT_NEAR(chi_squared_cdf(x, nu), p, 1e-11) << "nu=" << nu << " p=" << p;
    }
  EXPECT_THROW(chi_squared_quantile(0.0, 3), std::invalid_argument);
  EXPECT_THROW(chi_squared_quantile(0.5, 0), std::invalid_argument);
  EXPECT_THROW(chi_squared_quantile(0.5, kNaN), std::invalid_argument);
}

// Guards: the SP 1065 Table 5 edf formulas (values computed by hand from the table).
TEST(AllanEdf, Table5) {
  // N = 1025 phase points, m = 1 / 4.
  EXPECT_NEAR(allan_edf(1025, 1, AllanNoise::WhiteFM), (3 * 1024 / 2.0 - 2 * 1023 / 1025.0) * 4 / 9.0, 1e-9);
  EXPECT_NEAR(allan_edf(1025, 4, AllanNoise::WhitePM), 1026.0 * 1017 / (2 * 1021.0), 1e-9);
  EXPECT_NEAR(allan_edf(1025, 1, AllanNoise::FlickerFM), 2 * 1023.0 * 1023 / (2.3 * 1025 - 4.9), 1e-9);
  EXPECT_NEAR(allan_edf(1025, 4, AllanNoise::FlickerFM), 5 * 1025.0 * 1025 / (16.0 * (1025 + 12)), 1e-9);
  EXPECT_NEAR(allan_edf(1025, 4, AllanNoise::RandomWalkFM),
              1023.0 / (4 * 1022.0 * 1022) * (1024.0 * 1024 - 12 * 1024 + 64), 1e-9);
  EXPECT_NEAR(allan_edf(1025, 4, AllanNoise::FlickerPM),
              std::exp(std::sqrt(std::log(1024 / 8.0) * std::log(9 * 1024 / 4.0))), 1e-9);
  EXPECT_GE(allan_edf(9, 4, AllanNoise::FlickerPM), 1.0);  // clamped where the formula fails
  EXPECT_THROW(allan_edf(8, 4, AllanNoise::WhiteFM), std::invalid_argument);
  EXPECT_THROW(allan_edf(1025, 4, AllanNoise::Auto), std::invalid_argument);
}

// Guards: reading a channel of an IMU record gives the same curve as the
// copied series, τ₀ from the time tags; gaps and disorder are refused.
TEST(AllanDeviation, ImuRecordChannel) {
  const std::vector<double> y = white_noise(500, 1e-3, 9);
  std::vector<ImuSample> rec(y.size());
  for (std::size_t k = 0; k < y.size(); ++k) {
    rec[k].device_time_ns = 1'000'000'000'000 + static_cast<GpsTimeNs>(k) * 5'000'000;  // 200 Hz
    rec[k].gyro_radps = {0.0, y[k], 0.0};
  }
  const AllanResult a = allan_deviation(rec, ImuChannel::GyroY);
  const AllanResult b = allan_deviation(y, 0.005);
  EXPECT_NEAR(a.sample_interval_s, 0.005, 1e-15);
  ASSERT_EQ(a.points.size(), b.points.size());
  for (std::size_t k = 0; k < a.points.size(); ++k) EXPECT_DOUBLE_EQ(a.points[k].adev, b.points[k].adev);
  auto gap = rec;
  for (std::size_t k = 300; k < gap.size(); ++k) gap[k].device_time_ns += 20'000'000;
  EXPECT_THROW(allan_deviation(gap, ImuChannel::GyroY), std::invalid_argument);
  auto dup = rec;
  dup[10].device_time_ns = dup[9].device_time_ns;
  EXPECT_THROW(allan_deviation(dup, ImuChannel::GyroY), std::invalid_argument);
}

// Guards: bad input is refused with a message naming the problem.
TEST(AllanDeviation, Errors) {
  std::vector<double> y = white_noise(100, 1.0, 1);
  y[37] = kNaN;
  try {
    allan_deviation(y, 0.01);
    FAIL() << "NaN accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample 37"), std::string::npos) << e.what();
  }
  y[37] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(allan_deviation(y, 0.01), std::invalid_argument);
  y[37] = 0.0;
  EXPECT_THROW(allan_deviation(std::vector<double>{1.0, 2.0}, 0.01), std::invalid_argument);
  EXPECT_THROW(allan_deviation(y, 0.0), std::invalid_argument);
  EXPECT_THROW(allan_deviation(y, kNaN), std::invalid_argument);
  AllanOptions o;
  o.averaging_factors = {50};  // m_max = 49
  EXPECT_THROW(allan_deviation(y, 0.01, o), std::invalid_argument);
  o.averaging_factors = {0};
  EXPECT_THROW(allan_deviation(y, 0.01, o), std::invalid_argument);
  AllanOptions c;
  c.confidence = 1.0;
  EXPECT_THROW(allan_deviation(y, 0.01, c), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// Bias stability

// Guards: B_s = std(ddof = 1) of whole-block means / K; the partial block is unused.
TEST(BiasStability, HandCase) {
  const std::vector<double> y{1, 1, 2, 2, 4, 4, 0, 0, 9};
  BiasStabilityOptions o;
  o.smoothing_s = 2.0;
  o.scale_factor = 2.0;
  const BiasStability b = bias_stability(y, 1.0, o);
  EXPECT_EQ(b.blocks, 4u);
  EXPECT_EQ(b.block_samples, 2u);
  EXPECT_NEAR(b.value, std::sqrt(8.75 / 3.0) / 2.0, 1e-14);
  EXPECT_NEAR(b.mean, 1.75 / 2.0, 1e-14);
  EXPECT_DOUBLE_EQ(b.smoothing_s, 2.0);
  ASSERT_GE(b.budget.components().size(), 2u);
  EXPECT_NEAR(b.budget.components()[0].standard_uncertainty, b.value / std::sqrt(6.0), 1e-14);
  EXPECT_NEAR(b.budget.components()[0].degrees_of_freedom, 3.0, 0);
  EXPECT_NEAR(b.U, b.k * b.u_c, 1e-15);
}

// Guards: the smoothing times 1/10/100 s scale as white noise predicts, and bad
// input is refused.
TEST(BiasStability, SmoothingTimesAndErrors) {
  const std::vector<double> y = white_noise(200'000, 1e-3, 21);  // 100 Hz, 2000 s
  for (double ts : {1.0, 10.0, 100.0}) {
    BiasStabilityOptions o;
    o.smoothing_s = ts;
    const BiasStability b = bias_stability(y, 0.01, o);
    const double truth = 1e-3 / std::sqrt(ts / 0.01);
    EXPECT_NEAR(b.value, truth, 3.0 * b.u_c) << ts;
    EXPECT_DOUBLE_EQ(b.smoothing_s, ts);
  }
  BiasStabilityOptions o;
  o.smoothing_s = 800.0;  // 2 blocks only
  EXPECT_THROW(bias_stability(y, 0.01, o), std::invalid_argument);
  o.smoothing_s = 0.001;
  EXPECT_THROW(bias_stability(y, 0.01, o), std::invalid_argument);
  o = {};
  o.scale_factor = 0.0;
  EXPECT_THROW(bias_stability(y, 0.01, o), std::invalid_argument);
  auto bad = y;
  bad[5] = kNaN;
  EXPECT_THROW(bias_stability(bad, 0.01), std::invalid_argument);
}

// Guards: the GUM budget of B_s against a JJF 1059.2 Monte Carlo: the device's
// true scale factor varies with u(K), the record is white noise of known
// density. u_c must agree with the spread of B_s, and U must cover the true
// B_s in ≈ 95 % of trials.
TEST(BiasStability, MonteCarloValidatesBudget) {
  const int trials = 1000;
  const double tau0 = 0.1, sigma = 2e-4, uK = 0.05;
  const std::size_t n = 4000;  // 400 s → 40 blocks of 10 s
  const double truth = sigma / std::sqrt(10.0 / tau0);
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::vector<double> y(n), values;
  double uc_sum = 0.0;
  int covered = 0;
  for (int t = 0; t < trials; ++t) {
    const double K_true = 1.0 + uK * nd(rng);
    for (auto& v : y) v = K_true * sigma * nd(rng);
    BiasStabilityOptions o;
    o.scale_factor = 1.0;
    o.scale_factor_u = uK;
    const BiasStability b = bias_stability(y, tau0, o);
    values.push_back(b.value);
    uc_sum += b.u_c;
    covered += std::abs(b.value - truth) <= b.U;
  }
  double mean = 0.0;
  for (double v : values) mean += v;
  mean /= trials;
  double ss = 0.0;
  for (double v : values) ss += (v - mean) * (v - mean);
  const double mc_std = std::sqrt(ss / (trials - 1));
  EXPECT_NEAR(uc_sum / trials / mc_std, 1.0, 0.12);
  EXPECT_NEAR(covered / double(trials), 0.95, 0.025);
  EXPECT_NEAR(mean, truth, 0.03 * truth);
}

}  // namespace
}  // namespace navcal::core
