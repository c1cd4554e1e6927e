#pragma once
// Gyro scale factor by least squares over a set of table rates (SPEC §7.2.2,
// after JJF 1536 7.1.1; GJB 2426A / IEEE 952 practice).
//
// Push one point per steady table rate: the true input rate Ω_j about the
// sensitive axis (table rate plus the earth-rate component along the axis) and
// the mean output F̄_j over a whole number of turns, with the experimental
// standard deviation of that mean. fit() gives
//   K  = [MΣΩF − ΣΩΣF]/[MΣΩ² − (ΣΩ)²],   F₀ = F̄ − K·Ω̄,
//   nonlinearity K_n = max_j |F̄_j − (KΩ_j + F₀)| / max_j |F̄_j|,
//   asymmetry    K_a = |K₊ − K₋| / K̄  (K₊, K₋ fitted by least squares on the
//                positive and on the negative rates separately, each with its
//                own intercept; K̄ = (K₊ + K₋)/2),
// each with an uncertainty budget: Type A from the fit residuals, Type B from
// the turntable's rate accuracy (SPEC §6.3.1.2 c, rectangular).
#include <string>
#include <vector>

#include "navcal/core/uncertainty.hpp"

namespace navcal::core {

/// Relative rate accuracy of the turntable as a function of rate (SPEC §6.3.1.2 c):
/// 5e-5 for |ω| ≥ 10 °/s, 1e-3 for 1 ≤ |ω| < 10 °/s, 1e-2 below 1 °/s.
/// A lab replaces it with its table's certificate values.
struct TurntableRateAccuracy {
  double high_rate_threshold_radps;  ///< 10 °/s
  double low_rate_threshold_radps;   ///< 1 °/s
  double relative_high;              ///< 5e-5
  double relative_mid;               ///< 1e-3
  double relative_low;               ///< 1e-2
  /// Half-width of the relative error at |rate| (rectangular distribution).
  double relative_half_width(double rate_radps) const;
  static TurntableRateAccuracy specification_default();
};

struct ScaleFactorPoint {
  double input_rate_radps;    ///< Ω_j, true input about the sensitive axis
  double mean_output_radps;   ///< F̄_j
  double std_of_mean_radps;   ///< s(F̄_j)/√n_j (0 when unknown)
  int samples;                ///< n_j
};

struct ScaleFactorResult {
  double K;                   ///< scale factor (output per input, ≈ 1 for a °/s output)
  double bias_radps;          ///< F₀, the fit's intercept
  double K_error_ppm;         ///< (K − 1)·10⁶
  double nonlinearity_ppm;    ///< K_n·10⁶
  double asymmetry_ppm;       ///< K_a·10⁶ (NaN when only one sign of rate was used)
  double residual_std_radps;  ///< s of the fit residuals (M − 2 dof)
  UncertaintyBudget K_budget;              ///< of K (dimensionless); U_ppm = U·10⁶
  UncertaintyBudget nonlinearity_budget;   ///< of K_n·10⁶ [ppm]
  UncertaintyBudget asymmetry_budget;      ///< of K_a·10⁶ [ppm]
  std::vector<double> residuals_radps;     ///< per point, for plots
};

class ScaleFactorEstimator {
 public:
  explicit ScaleFactorEstimator(TurntableRateAccuracy accuracy = TurntableRateAccuracy::specification_default());

  void add(const ScaleFactorPoint& p);
  std::size_t size() const { return points_.size(); }
  const std::vector<ScaleFactorPoint>& points() const { return points_; }

  /// Throws std::invalid_argument with a message naming the problem when there
  /// are fewer than 3 points, all rates are equal, or any value is non-finite.
  ScaleFactorResult fit() const;

  /// Version string stored with every result row.
  static constexpr const char* kVersion = "scale_factor/1";

 private:
  TurntableRateAccuracy accuracy_;
  std::vector<ScaleFactorPoint> points_;
};

}  // namespace navcal::core
