#pragma once
// Allan deviation and bias stability of a static rate record (§7.2.3, certificate
// rows 3–4): the overlapping Allan deviation with confidence intervals, the noise
// terms read off its slopes, and the bias stability B_s with its uncertainty budget.
//
// Units. The input is a rate series y_k sampled every τ₀ seconds, in SI: a gyro
// output in rad/s (or an accelerometer output in m/s²). Every result below is in
// the unit of the input ("[y]"), which for a gyro is:
//   adev                    [y]       = rad/s
//   angle random walk N     [y]·√s    = rad/√s        (1 °/√h = deg_to_rad(1)/60 rad/√s)
//   bias instability B      [y]       = rad/s
//   rate random walk K      [y]/√s    = rad/s^(3/2)   (1 °/h/√h = deg_to_rad(1)/3600/60 rad/s^(3/2))
//   bias stability B_s      [y]       = rad/s
// (for an accelerometer the same terms are velocity random walk m/s/√s, bias
// instability m/s², acceleration random walk m/s^(5/2)). Conversion to °/√h, °/h,
// °/h/√h happens at the edges (units.hpp).
//
// The estimator (NIST SP 1065, eq. 11, overlapping Allan variance) is evaluated
// from one cumulative-sum array of the mean-removed record — the only copy of the
// data made — in O(N) per averaging time, several averaging times per pass over
// the array in cache-sized blocks.
#include <cstddef>
#include <span>
#include <vector>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/uncertainty.hpp"

namespace navcal::core {

/// Which averaging factors m (τ = m·τ₀) the curve is evaluated at.
enum class AllanTauSpacing {
  Octave,  ///< m = 1, 2, 4, 8, … (the default; ≈ log2(N) points)
  Decade,  ///< m = 1, 2, 5, 10, 20, 50, … (1-2-5 per decade)
  All,     ///< every m = 1 … m_max. O(N²) in total: for short records only.
};

/// Power-law noise type (SP 1065 §5.2, α = exponent of f in the frequency PSD),
/// used to choose the equivalent-degrees-of-freedom formula. For a gyro rate
/// series "frequency" is the rate: white FM = angle random walk, flicker FM =
/// bias instability, random-walk FM = rate random walk, white PM = quantisation.
enum class AllanNoise {
  Auto,          ///< identify per τ from the local slope of the curve (see AllanPoint::noise)
  WhitePM,       ///< α = +2, σ ∝ τ^-1
  FlickerPM,     ///< α = +1, σ ∝ τ^-1 (log correction)
  WhiteFM,       ///< α =  0, σ ∝ τ^-1/2
  FlickerFM,     ///< α = −1, σ flat
  RandomWalkFM,  ///< α = −2, σ ∝ τ^+1/2
};

struct AllanOptions {
  AllanTauSpacing spacing = AllanTauSpacing::Octave;
  /// Explicit averaging factors (each ≥ 1, ≤ m_max); when non-empty they replace
  /// `spacing`. Sorted and de-duplicated by the estimator.
  std::vector<std::size_t> averaging_factors;
  /// Two-sided confidence level of the intervals, in (0, 1). Default 0.683 (±1σ,
  /// as SP 1065 plots its error bars); use 0.95 for a 95 % interval.
  double confidence = 0.683;
  /// Noise model for the degrees of freedom. Auto: from the local log-log slope
  /// of the Allan variance μ (σ² ∝ τ^μ): μ < −1.5 → white PM (white and flicker PM
  /// have the same slope; white PM is the more conservative choice at small m),
  /// −1.5 ≤ μ < −0.5 → white FM, −0.5 ≤ μ < 0.5 → flicker FM, μ ≥ 0.5 → random-walk FM.
  AllanNoise noise = AllanNoise::Auto;
  /// A point belongs to the −1/2 (angle random walk) or +1/2 (rate random walk)
  /// region when the local slope of the deviation is within this of the target.
  double slope_tolerance = 0.1;
  /// Block length (samples) of the cache-blocked kernel; ≥ 64. Only speed depends on it.
  std::size_t block_samples = 2048;
};

/// One point of the overlapping Allan deviation curve.
struct AllanPoint {
  std::size_t averaging_factor = 0;  ///< m
  double tau_s = 0.0;                ///< τ = m·τ₀ [s]
  double adev = 0.0;                 ///< σ_y(τ) [y]
  double adev_low = 0.0;             ///< lower confidence limit [y]
  double adev_high = 0.0;            ///< upper confidence limit [y]
  double edf = 0.0;                  ///< equivalent χ² degrees of freedom (SP 1065 Table 5)
  AllanNoise noise = AllanNoise::WhiteFM;  ///< noise type the edf was computed for (never Auto)
  std::size_t terms = 0;             ///< number of second differences summed, N_phase − 2m
  double local_slope = 0.0;          ///< d ln σ / d ln τ at this point (neighbours; one-sided at the ends)
};

/// A noise coefficient read off the curve by fitting a line of fixed slope.
struct AllanNoiseTerm {
  bool found = false;      ///< false when no point of the curve has the required slope
  double value = 0.0;      ///< the coefficient (unit: see the header comment); NaN when !found
  double low = 0.0;        ///< from the points' confidence limits, same level as the curve
  double high = 0.0;
  double tau_min_s = 0.0;  ///< range of τ the fit used
  double tau_max_s = 0.0;
  std::size_t points = 0;  ///< number of curve points used
};

struct AllanResult {
  double sample_interval_s = 0.0;  ///< τ₀
  std::size_t samples = 0;         ///< N (rate samples)
  double mean = 0.0;               ///< mean of the record [y] (removed before the analysis)
  double confidence = 0.0;         ///< level of every [low, high] below
  std::vector<AllanPoint> points;  ///< ascending τ

  /// Angle random walk N [y·√s]: line of slope −1/2 through the white-FM region,
  /// read at τ = 1 s (σ(τ) = N/√τ). Fit in ln σ, weighted by each point's edf.
  AllanNoiseTerm angle_random_walk;
  /// Bias instability B [y]: the minimum of the curve / 0.664 (IEEE Std 952
  /// Annex C: flicker noise gives σ = B·√(2 ln2/π) ≈ 0.664·B on its flat part).
  /// `found` is false when the minimum lies at the first or last τ (no flat
  /// region resolved); `value` then still holds that end point's minimum / 0.664,
  /// an upper bound when the curve is still falling.
  AllanNoiseTerm bias_instability;
  double bias_instability_tau_s = 0.0;  ///< τ of the minimum
  /// Rate random walk K [y/√s]: line of slope +1/2, read at τ = 3 s
  /// (σ(τ) = K·√(τ/3)). Fit as for the angle random walk.
  AllanNoiseTerm rate_random_walk;
};

/// Overlapping Allan deviation of `rate` (SI, sampled every `sample_interval_s`
/// > 0 seconds). m runs up to m_max = ⌊(N − 1)/2⌋, so every τ has at least two
/// second differences. Throws std::invalid_argument for fewer than 3 samples, a
/// non-finite sample (naming its index), a bad interval or bad options.
AllanResult allan_deviation(std::span<const double> rate, double sample_interval_s,
                            const AllanOptions& options = {});

/// The channel of an IMU record an analysis reads.
enum class ImuChannel { GyroX, GyroY, GyroZ, AccelX, AccelY, AccelZ };

/// Same, reading one channel of an IMU record directly (no copy of the channel).
/// τ₀ is the mean spacing of the device time tags; throws when tags are not
/// strictly increasing or one interval differs from τ₀ by more than
/// `max_interval_deviation` (relative, default 0.5: a lost sample or a gap).
AllanResult allan_deviation(std::span<const ImuSample> record, ImuChannel channel, const AllanOptions& options = {},
                            double max_interval_deviation = 0.5);

// Building blocks of the confidence intervals, public so that callers and tests
// can check them against tables.

/// Equivalent degrees of freedom of the overlapping Allan variance (SP 1065 §5.3,
/// Table 5), for `phase_points` = N_rate + 1 phase points and averaging factor m.
/// `noise` must not be Auto. Throws for m < 1 or phase_points < 2m + 1.
double allan_edf(std::size_t phase_points, std::size_t averaging_factor, AllanNoise noise);

/// Quantile of the χ² distribution with ν > 0 (fractional allowed) degrees of
/// freedom: the x with P(χ²_ν ≤ x) = p, p in (0, 1). Regularised incomplete gamma
/// (series / Lentz continued fraction), inverted by safeguarded Newton from the
/// Wilson–Hilferty start; relative accuracy ≈ 1e-12.
double chi_squared_quantile(double p, double nu);
/// P(χ²_ν ≤ x), x ≥ 0.
double chi_squared_cdf(double x, double nu);

// ---------------------------------------------------------------------------
// Bias stability (§7.2.3): B_s = std(ddof = 1) of the non-overlapping means over
// the smoothing time, divided by the scale factor K, 1σ.

struct BiasStabilityOptions {
  /// Smoothing (averaging) time [s]; the spec names 1, 10 and 100 s; default 10 s.
  /// Rounded to a whole number of samples, which must be ≥ 1. A trailing partial
  /// block is not used.
  double smoothing_s = 10.0;
  /// Scale factor K of the channel (output per input, dimensionless when the
  /// terminal outputs SI rate) and its standard uncertainty u(K) — the value
  /// and the uncertainty from the scale-factor calibration (§7.2.2).
  double scale_factor = 1.0;
  double scale_factor_u = 0.0;
  /// Further budget terms, in the unit of the result [y] (sensitivity applied
  /// as given), e.g. a Type B term for the foundation's residual vibration.
  std::vector<UncertaintyComponent> extra_components;
  CoveragePolicy coverage = CoveragePolicy::StudentT95WhenSmall;
};

struct BiasStability {
  double value = 0.0;        ///< B_s [y] (rad/s for a gyro; the CLI prints °/h)
  double smoothing_s = 0.0;  ///< the smoothing time actually used (whole samples) [s]
  std::size_t block_samples = 0;  ///< samples per mean
  std::size_t blocks = 0;         ///< number of means n
  double mean = 0.0;              ///< mean of the block means / K [y] (the bias estimate)
  /// Budget of B_s: "repeatability of the standard deviation" (Type A,
  /// u = B_s/√(2(n−1)), the standard deviation of a normal-sample standard
  /// deviation to first order, ν = n − 1), "scale factor" (c = −B_s/K, u(K)),
  /// then the extra components.
  UncertaintyBudget budget;
  double u_c = 0.0;  ///< combined standard uncertainty [y]
  double k = 0.0;    ///< coverage factor
  double U = 0.0;    ///< expanded uncertainty [y]
};

/// Throws std::invalid_argument for a non-finite sample, a bad interval or
/// options, or a record shorter than three smoothing blocks.
BiasStability bias_stability(std::span<const double> rate, double sample_interval_s,
                             const BiasStabilityOptions& options = {});
/// Same on one channel of an IMU record (τ₀ from the device time tags, checked as
/// for allan_deviation).
BiasStability bias_stability(std::span<const ImuSample> record, ImuChannel channel,
                             const BiasStabilityOptions& options = {}, double max_interval_deviation = 0.5);

}  // namespace navcal::core
