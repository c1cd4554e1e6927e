#include "navcal/core/allan.hpp"

#include "analysis_buffer.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>

namespace navcal::core {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// √(2 ln 2 / π) ≈ 0.664: the flat level of the Allan deviation of flicker rate
/// noise, σ = 0.664·B (IEEE Std 952-1997 Annex C).
const double kFlickerFloor = std::sqrt(2.0 * std::numbers::ln2 / std::numbers::pi);

// ---------------------------------------------------------------------------
// Input access. The estimator reads the record through a callable so that a
// channel of an ImuSample record is read in place, without a copy.

template <class Get>
double checked_mean(std::size_t n, const Get& get, const char* what) {
  // Neumaier-compensated sum: the mean of 7 M samples to full precision.
  double sum = 0.0, comp = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double y = get(k);
    if (!std::isfinite(y))
      throw std::invalid_argument(std::string(what) + ": sample " + std::to_string(k) +
                                  " is not finite; remove or repair it before the analysis");
    const double t = sum + y;
    comp += std::abs(sum) >= std::abs(y) ? (sum - t) + y : (y - t) + sum;
    sum = t;
  }
  return (sum + comp) / static_cast<double>(n);
}

/// c[0] = 0, c[k] = Σ_{j<k} (y_j − mean): the phase record divided by τ₀. Removing
/// the mean first keeps c small (a random walk, not a ramp), so the second
/// differences c[i+2m] − 2c[i+m] + c[i] lose no digits to cancellation; the
/// Allan variance does not depend on a constant offset.
template <class Get>
detail::LargeBuffer<double> cumulative_phase(std::size_t n, const Get& get, double mean) {
  detail::LargeBuffer<double> c(n + 1);
  double sum = 0.0, comp = 0.0;
  c[0] = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double y = get(k) - mean;
    const double t = sum + y;
    comp += std::abs(sum) >= std::abs(y) ? (sum - t) + y : (y - t) + sum;
    sum = t;
    c[k + 1] = sum + comp;
  }
  return c;
}

/// Σ_i (c[i+2m] − 2c[i+m] + c[i])², i = 0 … N_phase − 2m − 1, for every m in `ms`
/// (ascending). One pass over c in blocks of `block` indices: within a block the
/// stream c[b…] is shared by every τ and, for octave spacing, c[b+2m…] of one τ
/// is c[b+m'…] of the next (m' = 2m), so each block of each stream is read from
/// memory once and reused from cache. Partial sums per block keep the rounding
/// error of the long sums small.
std::vector<double> second_difference_sums(const detail::LargeBuffer<double>& c, const std::vector<std::size_t>& ms,
                                           std::size_t block) {
  using Map = Eigen::Map<const Eigen::ArrayXd>;
  const std::size_t n_phase = c.size();
  std::vector<double> sums(ms.size(), 0.0);
  const std::size_t count0 = n_phase - 2 * ms.front();
  for (std::size_t b = 0; b < count0; b += block) {
    for (std::size_t k = 0; k < ms.size(); ++k) {
      const std::size_t m = ms[k];
      const std::size_t count = n_phase - 2 * m;
      if (count <= b) break;  // counts fall with m: no later τ reaches this block either
      const auto len = static_cast<Eigen::Index>(std::min(block, count - b));
      const Map x0(c.data() + b, len);
      const Map x1(c.data() + b + m, len);
      const Map x2(c.data() + b + 2 * m, len);
      sums[k] += (x2 - 2.0 * x1 + x0).square().sum();
    }
  }
  return sums;
}

std::vector<std::size_t> averaging_factors(std::size_t n, const AllanOptions& o) {
  const std::size_t m_max = (n - 1) / 2;
  std::vector<std::size_t> ms;
  if (!o.averaging_factors.empty()) {
    ms = o.averaging_factors;
    std::sort(ms.begin(), ms.end());
    ms.erase(std::unique(ms.begin(), ms.end()), ms.end());
    if (ms.front() < 1 || ms.back() > m_max)
      throw std::invalid_argument("Allan deviation: averaging factors must lie in [1, " + std::to_string(m_max) +
                                  "] for " + std::to_string(n) + " samples");
    return ms;
  }
  switch (o.spacing) {
    case AllanTauSpacing::Octave:
      for (std::size_t m = 1; m <= m_max; m *= 2) ms.push_back(m);
      break;
    case AllanTauSpacing::Decade:
      for (std::size_t dec = 1; dec <= m_max; dec *= 10)
        for (std::size_t f : {1u, 2u, 5u})
          if (f * dec <= m_max) ms.push_back(f * dec);
      break;
    case AllanTauSpacing::All:
      for (std::size_t m = 1; m <= m_max; ++m) ms.push_back(m);
      break;
  }
  return ms;
}

void check_options(const AllanOptions& o) {
  if (!(o.confidence > 0.0 && o.confidence < 1.0))
    throw std::invalid_argument("Allan deviation: confidence must lie in (0, 1), got " + std::to_string(o.confidence));
  if (!(o.slope_tolerance > 0.0 && o.slope_tolerance < 0.5))
    throw std::invalid_argument("Allan deviation: slope_tolerance must lie in (0, 0.5), got " +
                                std::to_string(o.slope_tolerance));
  if (o.block_samples < 64) throw std::invalid_argument("Allan deviation: block_samples must be >= 64");
}

void check_interval(double tau0) {
  if (!(tau0 > 0.0) || !std::isfinite(tau0))
    throw std::invalid_argument("Allan deviation: sample interval must be finite and > 0 s, got " +
                                std::to_string(tau0));
}

AllanNoise noise_from_slope(double adev_slope) {
  if (!std::isfinite(adev_slope)) return AllanNoise::WhiteFM;
  const double mu = 2.0 * adev_slope;  // σ² ∝ τ^μ
  if (mu < -1.5) return AllanNoise::WhitePM;
  if (mu < -0.5) return AllanNoise::WhiteFM;
  if (mu < 0.5) return AllanNoise::FlickerFM;
  return AllanNoise::RandomWalkFM;
}

/// Weighted (by edf) fit of a line of fixed slope in ln σ – ln τ, evaluated where
/// `shift(τ)` says: value = exp(Σ w (ln σ + shift)/Σ w). The limits are the same
/// weighted means of the points' limits: exact when the points' errors are fully
/// correlated (overlapping estimates at neighbouring τ nearly are), conservative
/// otherwise.
template <class Shift>
AllanNoiseTerm fit_fixed_slope(const std::vector<AllanPoint>& pts, double target_slope, double tol,
                               const Shift& shift) {
  AllanNoiseTerm t;
  double w_sum = 0.0, v = 0.0, lo = 0.0, hi = 0.0;
  for (const auto& p : pts) {
    if (!(p.adev > 0.0) || !(std::abs(p.local_slope - target_slope) <= tol)) continue;
    const double s = shift(p.tau_s);
    w_sum += p.edf;
    v += p.edf * (std::log(p.adev) + s);
    lo += p.edf * (std::log(p.adev_low) + s);
    hi += p.edf * (std::log(p.adev_high) + s);
    if (t.points == 0) t.tau_min_s = p.tau_s;
    t.tau_max_s = p.tau_s;
    ++t.points;
  }
  if (t.points == 0) {
    t.value = t.low = t.high = kNaN;
    return t;
  }
  t.found = true;
  t.value = std::exp(v / w_sum);
  t.low = std::exp(lo / w_sum);
  t.high = std::exp(hi / w_sum);
  return t;
}

template <class Get>
AllanResult allan_impl(std::size_t n, const Get& get, double tau0, const AllanOptions& o) {
  check_interval(tau0);
  check_options(o);
  if (n < 3)
    throw std::invalid_argument("Allan deviation: need at least 3 samples, got " + std::to_string(n));
  const std::vector<std::size_t> ms = averaging_factors(n, o);

  AllanResult r;
  r.sample_interval_s = tau0;
  r.samples = n;
  r.confidence = o.confidence;
  r.mean = checked_mean(n, get, "Allan deviation");
  const detail::LargeBuffer<double> c = cumulative_phase(n, get, r.mean);
  const std::vector<double> sums = second_difference_sums(c, ms, o.block_samples);

  const std::size_t n_phase = n + 1;
  r.points.resize(ms.size());
  for (std::size_t k = 0; k < ms.size(); ++k) {
    auto& p = r.points[k];
    const auto m = static_cast<double>(ms[k]);
    p.averaging_factor = ms[k];
    p.tau_s = m * tau0;
    p.terms = n_phase - 2 * ms[k];
    // SP 1065 eq. 11 with x = τ₀·c: σ² = Σ(Δ²x)² / (2 m² τ₀² (N − 2m)).
    p.adev = std::sqrt(sums[k] / (2.0 * m * m * static_cast<double>(p.terms)));
  }
  // Local slopes d ln σ / d ln τ, central where both neighbours exist.
  for (std::size_t k = 0; k < r.points.size(); ++k) {
    if (r.points.size() < 2) {
      r.points[k].local_slope = kNaN;
      break;
    }
    const std::size_t a = k == 0 ? 0 : k - 1;
    const std::size_t b = k + 1 == r.points.size() ? k : k + 1;
    const auto& pa = r.points[a];
    const auto& pb = r.points[b];
    r.points[k].local_slope =
        (std::log(pb.adev) - std::log(pa.adev)) / (std::log(pb.tau_s) - std::log(pa.tau_s));
  }
  const double p_low = (1.0 - o.confidence) / 2.0;
  const double p_high = (1.0 + o.confidence) / 2.0;
  for (auto& p : r.points) {
    p.noise = o.noise == AllanNoise::Auto ? noise_from_slope(p.local_slope) : o.noise;
    p.edf = allan_edf(n_phase, p.averaging_factor, p.noise);
    // ν s²/σ² ~ χ²_ν  →  σ² in [ν s²/χ²_{p_high}, ν s²/χ²_{p_low}].
    p.adev_low = p.adev * std::sqrt(p.edf / chi_squared_quantile(p_high, p.edf));
    p.adev_high = p.adev * std::sqrt(p.edf / chi_squared_quantile(p_low, p.edf));
  }

  const double tol = o.slope_tolerance;
  r.angle_random_walk = fit_fixed_slope(r.points, -0.5, tol, [](double tau) { return 0.5 * std::log(tau); });
  r.rate_random_walk = fit_fixed_slope(r.points, +0.5, tol, [](double tau) { return 0.5 * std::log(3.0 / tau); });

  std::size_t i_min = r.points.size();
  for (std::size_t k = 0; k < r.points.size(); ++k)
    if (r.points[k].adev > 0.0 && (i_min == r.points.size() || r.points[k].adev < r.points[i_min].adev)) i_min = k;
  auto& bi = r.bias_instability;
  if (i_min == r.points.size()) {
    bi.value = bi.low = bi.high = kNaN;
    r.bias_instability_tau_s = kNaN;
  } else {
    const auto& p = r.points[i_min];
    bi.found = i_min > 0 && i_min + 1 < r.points.size();
    bi.value = p.adev / kFlickerFloor;
    bi.low = p.adev_low / kFlickerFloor;
    bi.high = p.adev_high / kFlickerFloor;
    bi.tau_min_s = bi.tau_max_s = p.tau_s;
    bi.points = 1;
    r.bias_instability_tau_s = p.tau_s;
  }
  return r;
}

double channel_value(const ImuSample& s, ImuChannel ch) {
  switch (ch) {
    case ImuChannel::GyroX: return s.gyro_radps.x();
    case ImuChannel::GyroY: return s.gyro_radps.y();
    case ImuChannel::GyroZ: return s.gyro_radps.z();
    case ImuChannel::AccelX: return s.accel_mps2.x();
    case ImuChannel::AccelY: return s.accel_mps2.y();
    case ImuChannel::AccelZ: return s.accel_mps2.z();
  }
  return kNaN;
}

/// Mean sample interval of an IMU record from its device time tags, after
/// checking that the record is evenly sampled.
double imu_sample_interval(std::span<const ImuSample> rec, double max_dev, const char* what) {
  if (rec.size() < 2) throw std::invalid_argument(std::string(what) + ": need at least 2 IMU samples");
  if (!(max_dev > 0.0)) throw std::invalid_argument(std::string(what) + ": max_interval_deviation must be > 0");
  const double tau0 = seconds_between(rec.front().device_time_ns, rec.back().device_time_ns) /
                      static_cast<double>(rec.size() - 1);
  for (std::size_t k = 1; k < rec.size(); ++k) {
    const double dt = seconds_between(rec[k - 1].device_time_ns, rec[k].device_time_ns);
    if (!(dt > 0.0))
      throw std::invalid_argument(std::string(what) + ": device time tag of sample " + std::to_string(k) +
                                  " is not after the previous one; sort and de-duplicate the record");
    if (std::abs(dt - tau0) > max_dev * tau0)
      throw std::invalid_argument(std::string(what) + ": interval before sample " + std::to_string(k) + " is " +
                                  std::to_string(dt) + " s against a mean of " + std::to_string(tau0) +
                                  " s (lost samples or a gap); analyse the gap-free parts separately");
  }
  return tau0;
}

// ---------------------------------------------------------------------------
// Regularised incomplete gamma P(a, x) (Numerical Recipes §6.2 formulation:
// series for x < a + 1, Lentz continued fraction for Q otherwise).

/// ln(x^a e^(−x) / Γ(a)). For large a the direct sum of terms of size ≈ a ln a
/// would lose digits (4e-9 relative at a = 2.5e6, where the Allan edf of a long
/// record lands), so it is regrouped around x = a with Stirling's series:
/// ln Γ(a) = (a − ½) ln a − a + ½ ln 2π + 1/(12a) − 1/(360a³) + 1/(1260a⁵) − 1/(1680a⁷).
double log_gamma_prefactor(double a, double x) {
  if (a < 100.0) return -x + a * std::log(x) - std::lgamma(a);
  const double d = (x - a) / a;
  const double ia = 1.0 / a, ia2 = ia * ia;
  const double stirling = ia * (1.0 / 12.0 - ia2 * (1.0 / 360.0 - ia2 * (1.0 / 1260.0 - ia2 / 1680.0)));
  return a * (std::log1p(d) - d) + 0.5 * std::log(a) - 0.5 * std::log(2.0 * std::numbers::pi) - stirling;
}

double gamma_p_series(double a, double x) {
  double term = 1.0 / a, sum = term;
  // The terms shrink once n > x − a; about 10·√a further terms reach 1e-16.
  const int max_terms = 1000 + static_cast<int>(20.0 * std::sqrt(a) + 2.0 * std::abs(x - a));
  for (int n = 1; n <= max_terms; ++n) {
    term *= x / (a + n);
    sum += term;
    if (std::abs(term) < std::abs(sum) * 1e-17) return sum * std::exp(log_gamma_prefactor(a, x));
  }
  throw std::invalid_argument("incomplete gamma series did not converge (a=" + std::to_string(a) +
                              ", x=" + std::to_string(x) + ")");
}

double gamma_q_fraction(double a, double x) {
  constexpr double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  const int max_terms = 1000 + static_cast<int>(20.0 * std::sqrt(a) + 2.0 * std::abs(x - a));
  for (int i = 1; i <= max_terms; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < 1e-16) return std::exp(log_gamma_prefactor(a, x)) * h;
  }
  throw std::invalid_argument("incomplete gamma continued fraction did not converge (a=" + std::to_string(a) +
                              ", x=" + std::to_string(x) + ")");
}

double gamma_p(double a, double x) {
  if (x <= 0.0) return 0.0;
  return x < a + 1.0 ? gamma_p_series(a, x) : 1.0 - gamma_q_fraction(a, x);
}

/// Φ⁻¹(p) to ≈1e-9 (P. J. Acklam's rational approximation), used only as the
/// starting point of the χ² inversion.
double normal_quantile(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                                 1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                                 6.680131188771972e+01,  -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                                 -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                                 3.754408661907416e+00};
  constexpr double p_low = 0.02425;
  if (p < p_low) {
    const double q = std::sqrt(-2.0 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  }
  if (p > 1.0 - p_low) return -normal_quantile(1.0 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
}

}  // namespace

double chi_squared_cdf(double x, double nu) {
  if (!(nu > 0.0) || !std::isfinite(nu))
    throw std::invalid_argument("chi-squared: degrees of freedom must be finite and > 0, got " + std::to_string(nu));
  if (!(x >= 0.0)) throw std::invalid_argument("chi-squared: x must be >= 0, got " + std::to_string(x));
  if (std::isinf(x)) return 1.0;
  return gamma_p(nu / 2.0, x / 2.0);
}

double chi_squared_quantile(double p, double nu) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("chi-squared quantile: p must lie in (0, 1), got " + std::to_string(p));
  if (!(nu > 0.0) || !std::isfinite(nu))
    throw std::invalid_argument("chi-squared quantile: degrees of freedom must be finite and > 0, got " +
                                std::to_string(nu));
  // Wilson–Hilferty start: (χ²/ν)^(1/3) ≈ normal with mean 1 − 2/(9ν), variance 2/(9ν).
  const double h = 2.0 / (9.0 * nu);
  const double w = 1.0 - h + normal_quantile(p) * std::sqrt(h);
  double x = w > 0.0 ? nu * w * w * w : nu * 1e-3;
  // Bracket [lo, hi] with cdf(lo) < p ≤ cdf(hi), then Newton steps, falling back
  // to bisection whenever a step leaves the bracket.
  double lo = 0.0, hi = x;
  while (chi_squared_cdf(hi, nu) < p) {
    lo = hi;
    hi *= 2.0;
  }
  const double a = nu / 2.0;
  const double log_norm = a * std::log(2.0) + std::lgamma(a);
  for (int it = 0; it < 300; ++it) {
    const double f = chi_squared_cdf(x, nu) - p;
    if (f == 0.0) return x;
    if (f < 0.0) lo = x; else hi = x;
    const double log_pdf = (a - 1.0) * std::log(x) - x / 2.0 - log_norm;
    double next = x - f / std::exp(log_pdf);
    if (!(next > lo && next < hi) || !std::isfinite(next)) next = 0.5 * (lo + hi);
    if (std::abs(next - x) <= 1e-14 * x || hi - lo <= 1e-15 * hi) return next;
    x = next;
  }
  return x;
}

double allan_edf(std::size_t phase_points, std::size_t averaging_factor, AllanNoise noise) {
  if (averaging_factor < 1 || phase_points < 2 * averaging_factor + 1)
    throw std::invalid_argument("Allan edf: need m >= 1 and at least 2m + 1 phase points (m=" +
                                std::to_string(averaging_factor) + ", N=" + std::to_string(phase_points) + ")");
  const auto N = static_cast<double>(phase_points);
  const auto m = static_cast<double>(averaging_factor);
  double edf = kNaN;
  // NIST SP 1065 Table 5 (Howe, Allan & Barnes), N = number of phase points.
  switch (noise) {
    case AllanNoise::WhitePM:
      edf = (N + 1.0) * (N - 2.0 * m) / (2.0 * (N - m));
      break;
    case AllanNoise::FlickerPM:
      edf = std::exp(std::sqrt(std::log((N - 1.0) / (2.0 * m)) * std::log((2.0 * m + 1.0) * (N - 1.0) / 4.0)));
      break;
    case AllanNoise::WhiteFM:
      edf = (3.0 * (N - 1.0) / (2.0 * m) - 2.0 * (N - 2.0) / N) * 4.0 * m * m / (4.0 * m * m + 5.0);
      break;
    case AllanNoise::FlickerFM:
      // m = 1: 2(N−2)²/(2.3N − 4.9); the square is in SP 1065 (without it the
      // edf would stay below 1 for any N).
      edf = averaging_factor == 1 ? 2.0 * (N - 2.0) * (N - 2.0) / (2.3 * N - 4.9)
                                  : 5.0 * N * N / (4.0 * m * (N + 3.0 * m));
      break;
    case AllanNoise::RandomWalkFM:
      edf = (N - 2.0) / (m * (N - 3.0) * (N - 3.0)) *
            ((N - 1.0) * (N - 1.0) - 3.0 * m * (N - 1.0) + 4.0 * m * m);
      break;
    case AllanNoise::Auto:
      throw std::invalid_argument("Allan edf: the noise type must be identified (not Auto)");
  }
  // The approximations lose validity for m close to N/2 (tiny N − 2m, logs < 0):
  // an estimate built from at least two differences has at least one degree of freedom.
  if (!(edf >= 1.0)) edf = 1.0;
  return edf;
}

AllanResult allan_deviation(std::span<const double> rate, double sample_interval_s, const AllanOptions& options) {
  return allan_impl(rate.size(), [rate](std::size_t k) { return rate[k]; }, sample_interval_s, options);
}

AllanResult allan_deviation(std::span<const ImuSample> record, ImuChannel channel, const AllanOptions& options,
                            double max_interval_deviation) {
  const double tau0 = imu_sample_interval(record, max_interval_deviation, "Allan deviation");
  return allan_impl(record.size(), [record, channel](std::size_t k) { return channel_value(record[k], channel); },
                    tau0, options);
}

// ---------------------------------------------------------------------------
// Bias stability.

namespace {

template <class Get>
BiasStability bias_stability_impl(std::size_t n, const Get& get, double tau0, const BiasStabilityOptions& o) {
  const char* what = "bias stability";
  if (!(tau0 > 0.0) || !std::isfinite(tau0))
    throw std::invalid_argument("bias stability: sample interval must be finite and > 0 s");
  if (!(o.smoothing_s > 0.0) || !std::isfinite(o.smoothing_s))
    throw std::invalid_argument("bias stability: smoothing time must be finite and > 0 s, got " +
                                std::to_string(o.smoothing_s));
  if (!std::isfinite(o.scale_factor) || o.scale_factor == 0.0)
    throw std::invalid_argument("bias stability: scale factor K must be finite and non-zero");
  if (!(o.scale_factor_u >= 0.0) || !std::isfinite(o.scale_factor_u))
    throw std::invalid_argument("bias stability: u(K) must be finite and >= 0");
  const double blocks_f = std::round(o.smoothing_s / tau0);
  if (blocks_f < 1.0)
    throw std::invalid_argument("bias stability: smoothing time " + std::to_string(o.smoothing_s) +
                                " s is shorter than one sample interval");
  const auto m = static_cast<std::size_t>(blocks_f);
  const std::size_t nb = n / m;
  if (nb < 3)
    throw std::invalid_argument("bias stability: the record (" + std::to_string(n) + " samples) holds fewer than 3 "
                                "smoothing blocks of " + std::to_string(m) + " samples; record longer or smooth less");

  std::vector<double> means(nb);
  for (std::size_t j = 0; j < nb; ++j) {
    double sum = 0.0, comp = 0.0;
    for (std::size_t k = j * m; k < (j + 1) * m; ++k) {
      const double y = get(k);
      if (!std::isfinite(y))
        throw std::invalid_argument(std::string(what) + ": sample " + std::to_string(k) +
                                    " is not finite; remove or repair it before the analysis");
      const double t = sum + y;
      comp += std::abs(sum) >= std::abs(y) ? (sum - t) + y : (y - t) + sum;
      sum = t;
    }
    means[j] = (sum + comp) / static_cast<double>(m);
  }
  double mean = 0.0;
  for (double v : means) mean += v;
  mean /= static_cast<double>(nb);
  double ss = 0.0;
  for (double v : means) ss += (v - mean) * (v - mean);
  const double s = std::sqrt(ss / static_cast<double>(nb - 1));
  const double K = std::abs(o.scale_factor);

  BiasStability r;
  r.value = s / K;
  r.smoothing_s = static_cast<double>(m) * tau0;
  r.block_samples = m;
  r.blocks = nb;
  r.mean = mean / o.scale_factor;
  const double nu = static_cast<double>(nb - 1);
  std::vector<UncertaintyComponent> comps;
  comps.push_back(type_a("repeatability of the standard deviation of the block means", r.value / std::sqrt(2.0 * nu),
                         nu));
  comps.push_back(type_b_from_certificate("scale factor K (§7.2.2)", o.scale_factor_u, 1.0, -r.value / K));
  for (const auto& c : o.extra_components) comps.push_back(c);
  r.budget = UncertaintyBudget(std::move(comps), o.coverage);
  r.u_c = r.budget.combined_standard_uncertainty();
  r.k = r.budget.coverage_factor();
  r.U = r.budget.expanded_uncertainty();
  return r;
}

}  // namespace

BiasStability bias_stability(std::span<const double> rate, double sample_interval_s,
                             const BiasStabilityOptions& options) {
  return bias_stability_impl(rate.size(), [rate](std::size_t k) { return rate[k]; }, sample_interval_s, options);
}

BiasStability bias_stability(std::span<const ImuSample> record, ImuChannel channel,
                             const BiasStabilityOptions& options, double max_interval_deviation) {
  const double tau0 = imu_sample_interval(record, max_interval_deviation, "bias stability");
  return bias_stability_impl(record.size(),
                             [record, channel](std::size_t k) { return channel_value(record[k], channel); }, tau0,
                             options);
}

}  // namespace navcal::core
