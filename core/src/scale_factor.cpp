#include "navcal/core/scale_factor.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "navcal/core/units.hpp"

namespace navcal::core {

// Uncertainty model (all budgets use CoveragePolicy::StudentT95WhenSmall)
// =========================================================================
// Inputs: the mean outputs F̄_j, each with a standard uncertainty u_j, and the
// true rates, which equal the set rates Ω_j up to the turntable's relative rate
// error ε_j, |ε_j| ≤ a_j (rectangular, SPEC §6.3.1.2 c). A rate error acts like
// an output error δF̄_j = K·Ω_j·ε_j, so every result y that is a function of the
// F̄_j has  ∂y/∂ε_j = (∂y/∂F̄_j)·K·Ω_j.
//
// u_j: std_of_mean_radps when given, with ν_j = n_j − 1 (ν_j = ∞ when the sample
// count is unknown, n_j < 2); otherwise the fit residual standard deviation,
// which is one estimate shared by all such points: those points form a single
// component with ν = dof of that residual std (a shared estimate must not be
// counted as independent components in Welch–Satterthwaite).
//
// K (slope): K = Σ c_j F̄_j with c_j = (Ω_j − Ω̄)/S_xx, S_xx = Σ(Ω − Ω̄)².
//  * Type A: the standard error of the slope from the residuals,
//      s_res·sqrt(M / (MΣΩ² − (ΣΩ)²)) = s_res/√S_xx,  ν = M − 2
//    (it contains repeatability and any nonlinearity the straight line misses).
//  * Type B, turntable rate accuracy: the rate error of a table is dominated by
//    its rate reference (clock, encoder scale), so it is taken as systematic:
//    fully correlated across the rates, ε_j = a_j·ξ with one ξ. Then
//      δK = K·ξ·Σ_j c_j Ω_j a_j   and, bounding the sum by its absolute terms,
//      u_B(K) = K·Σ_j |c_j Ω_j| a_j / √3.
//    With Σ c_j Ω_j = 1 this is K·a/√3 for equal a_j. For a set of ± rates all
//    c_j Ω_j = Ω_j²/S_xx ≥ 0, and the bound is the exact fully-correlated value.
//    Taking |·| makes it conservative for any other correlation: for standard
//    deviations s_j and any correlation coefficients r_ij ∈ [−1, 1],
//    Σ_ij s_i s_j r_ij ≤ (Σ_j |s_j|)² (GUM 5.2.2 eq. (16) with r = ±1), so the
//    linear sum covers errors of rate bands that move independently or in
//    opposite directions as well.
//
// Nonlinearity y = 10⁶·|r_p|/|F̄_q|, p = argmax |r_j|, q = argmax |F̄_j|, with the
// residual r_p = Σ_i (δ_ip − h_ip) F̄_i and the hat matrix
// h_ip = 1/M + (Ω_i − Ω̄)(Ω_p − Ω̄)/S_xx (linear in the F̄_i). Linearised:
//     ∂y/∂F̄_i = 10⁶·[sgn(r_p)(δ_ip − h_ip)/|F̄_q| − (|r_p|/F̄_q²)·sgn(F̄_q)·δ_iq].
// |∂|r|/∂r| = 1 also at r = 0, so the budget stays meaningful when y ≈ 0.
//  * Type A: Σ_i (∂y/∂F̄_i·u_j)², grouped as described above.
//  * Type B: a rate error common to all rates rescales the line and leaves the
//    residuals unchanged; only the part that varies from rate to rate enters, so
//    here the ε_j are independent per rate (rectangular, a_j):
//      u_B² = Σ_i (∂y/∂F̄_i·K·Ω_i·a_i)²/3.
//  Note: the maximum of |r_j| over M points is biased upwards by noise, so for a
//  linear terminal y ≈ the noise floor (about 2·u_A for M ≈ 12). Read a value
//  below about 2·U as "no nonlinearity above the noise floor".
//
// Asymmetry y = 10⁶·|K₊ − K₋|/|K̄|, K̄ = (K₊ + K₋)/2, K± = Σ_{j∈±} c±_j F̄_j by
// the fits on each sign of rate (rate 0 belongs to neither side). With
// d = K₊ − K₋:
//     ∂y/∂K₊ = 10⁶·[ sgn(d)/|K̄| − |d|·sgn(K̄)/(2K̄²)],
//     ∂y/∂K₋ = 10⁶·[−sgn(d)/|K̄| − |d|·sgn(K̄)/(2K̄²)],   ∂y/∂F̄_j = ∂y/∂K± · c±_j.
// At d = 0 both signs give the same |∂y/∂K±| = 10⁶/|K̄|, so U is meaningful there;
// |y − y_true| ≤ 10⁶|d − d_true|/|K̄| makes the interval cover the true value
// also when it is 0.
//  * Type A: as above; for points without std_of_mean the pooled residual std
//    of the two side fits (ν = M₊ + M₋ − 4) is used when it has a degree of
//    freedom, because a real asymmetry bends the single line and would inflate
//    its residuals; otherwise the single-line residual std (ν = M − 2).
//  * Type B: a rate error common to both directions cancels in K₊/K₋, so only a
//    direction-dependent error enters: the error of each direction is modelled
//    like that of K (systematic over the rates of that direction, bounded by the
//    |·| sum), independent between the two directions:
//      u(K±) = |K±|·Σ_{j∈±} |c±_j Ω_j| a_j / √3.

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string point_label(std::size_t j) { return "scale-factor point index " + std::to_string(j) + " (0-based)"; }

/// Straight-line least squares y = K·x + F₀ in centred form, which is the header's
/// K = [MΣxy − ΣxΣy]/[MΣx² − (Σx)²], F₀ = ȳ − K·x̄ rearranged to avoid cancellation.
struct LineFit {
  double K = kNaN;
  double F0 = kNaN;
  double mean_x = kNaN;
  double Sxx = kNaN;
  std::vector<double> weights;  ///< c_j = (x_j − x̄)/S_xx, K = Σ c_j y_j
  double rss = kNaN;            ///< Σ residual²
};

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  const std::size_t n = x.size();
  LineFit f;
  double sx = 0.0;
  double sy = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    sx += x[j];
    sy += y[j];
  }
  f.mean_x = sx / static_cast<double>(n);
  const double mean_y = sy / static_cast<double>(n);
  double sxx = 0.0;
  double sxy = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    const double dx = x[j] - f.mean_x;
    sxx += dx * dx;
    sxy += dx * (y[j] - mean_y);
  }
  f.Sxx = sxx;
  f.K = sxy / sxx;
  f.F0 = mean_y - f.K * f.mean_x;
  f.weights.resize(n);
  f.rss = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    f.weights[j] = (x[j] - f.mean_x) / sxx;
    const double r = y[j] - (f.K * x[j] + f.F0);
    f.rss += r * r;
  }
  return f;
}

std::size_t distinct_count(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return static_cast<std::size_t>(std::unique(v.begin(), v.end()) - v.begin());
}

double sign_of(double v) { return v < 0.0 ? -1.0 : 1.0; }

/// Adds the Type A components of a result y whose gradient with respect to the
/// mean outputs is `grad` (see the model at the top of this file).
void add_type_a_of_means(UncertaintyBudget& budget, const std::vector<ScaleFactorPoint>& pts,
                         const std::vector<double>& grad, double residual_std, double residual_dof,
                         const std::string& residual_source) {
  double var_means = 0.0;      // Σ (g_j u_j)² over points with std_of_mean
  double ws_denominator = 0.0; // Σ (g_j u_j)⁴/ν_j over the same points
  bool have_means = false;
  double grad_sq_residual = 0.0;  // Σ g_j² over points without std_of_mean
  bool have_residual = false;
  for (std::size_t j = 0; j < pts.size(); ++j) {
    if (pts[j].std_of_mean_radps > 0.0) {
      have_means = true;
      const double v = grad[j] * grad[j] * pts[j].std_of_mean_radps * pts[j].std_of_mean_radps;
      var_means += v;
      if (pts[j].samples >= 2) ws_denominator += v * v / static_cast<double>(pts[j].samples - 1);
    } else {
      have_residual = true;
      grad_sq_residual += grad[j] * grad[j];
    }
  }
  if (have_means) {
    // The points' means are independent: combine them into one component, its ν by
    // Welch–Satterthwaite over the points (∞ when no point states its sample count).
    const double nu = ws_denominator > 0.0 ? var_means * var_means / ws_denominator : kInf;
    budget.add(UncertaintyComponent{"repeatability of the mean outputs (std_of_mean of each point)", UncertaintyType::A,
                                    Distribution::Normal, std::sqrt(var_means), 1.0, nu});
  }
  if (have_residual) {
    budget.add(type_a("repeatability of the mean outputs from " + residual_source +
                          " (points without std_of_mean)",
                      residual_std * std::sqrt(grad_sq_residual), residual_dof, 1.0));
  }
}

void validate(const std::vector<ScaleFactorPoint>& pts) {
  if (pts.size() < 3)
    throw std::invalid_argument("scale factor needs at least 3 rate points (symmetric ± rates recommended), got " +
                                std::to_string(pts.size()));
  for (std::size_t j = 0; j < pts.size(); ++j) {
    const auto& p = pts[j];
    if (!std::isfinite(p.input_rate_radps))
      throw std::invalid_argument(point_label(j) + ": input rate is not finite; check the turntable rate record");
    if (!std::isfinite(p.mean_output_radps))
      throw std::invalid_argument(point_label(j) + ": mean output is not finite; re-measure or remove the point");
    if (!std::isfinite(p.std_of_mean_radps) || p.std_of_mean_radps < 0.0)
      throw std::invalid_argument(point_label(j) +
                                  ": standard deviation of the mean must be finite and >= 0 (0 when unknown)");
    if (p.samples < 0)
      throw std::invalid_argument(point_label(j) + ": sample count must be >= 0, got " + std::to_string(p.samples));
  }
  const double first = pts.front().input_rate_radps;
  const bool all_equal = std::all_of(pts.begin(), pts.end(),
                                     [first](const ScaleFactorPoint& p) { return p.input_rate_radps == first; });
  if (all_equal)
    throw std::invalid_argument("all " + std::to_string(pts.size()) + " scale-factor points have the same input rate (" +
                                std::to_string(first) + " rad/s): measure at two or more different rates");
}

}  // namespace

double TurntableRateAccuracy::relative_half_width(double rate_radps) const {
  if (!std::isfinite(rate_radps)) throw std::invalid_argument("turntable rate accuracy: rate is not finite");
  const double w = std::abs(rate_radps);
  if (w >= high_rate_threshold_radps) return relative_high;
  if (w >= low_rate_threshold_radps) return relative_mid;
  return relative_low;
}

TurntableRateAccuracy TurntableRateAccuracy::specification_default() {
  // SPEC §6.3.1.2 c (rate accuracy of the three-axis turntable).
  return {dps_to_radps(10.0), dps_to_radps(1.0), 5e-5, 1e-3, 1e-2};
}

ScaleFactorEstimator::ScaleFactorEstimator(TurntableRateAccuracy accuracy) : accuracy_(accuracy) {
  const auto& a = accuracy_;
  if (!(a.low_rate_threshold_radps > 0.0) || !(a.high_rate_threshold_radps >= a.low_rate_threshold_radps) ||
      !std::isfinite(a.high_rate_threshold_radps))
    throw std::invalid_argument("turntable rate accuracy: thresholds must satisfy 0 < low <= high < inf");
  for (double r : {a.relative_high, a.relative_mid, a.relative_low}) {
    if (!(r >= 0.0) || !std::isfinite(r))
      throw std::invalid_argument("turntable rate accuracy: relative accuracies must be finite and >= 0");
  }
}

void ScaleFactorEstimator::add(const ScaleFactorPoint& p) { points_.push_back(p); }

ScaleFactorResult ScaleFactorEstimator::fit() const {
  validate(points_);
  const std::vector<ScaleFactorPoint>& pts = points_;
  const std::size_t M = pts.size();

  std::vector<double> omega(M);
  std::vector<double> F(M);
  std::vector<double> a(M);
  for (std::size_t j = 0; j < M; ++j) {
    omega[j] = pts[j].input_rate_radps;
    F[j] = pts[j].mean_output_radps;
    a[j] = accuracy_.relative_half_width(omega[j]);
  }

  ScaleFactorResult res{};
  const LineFit line = fit_line(omega, F);
  res.K = line.K;
  res.bias_radps = line.F0;
  res.K_error_ppm = ratio_to_ppm(line.K - 1.0);
  res.residuals_radps.resize(M);
  for (std::size_t j = 0; j < M; ++j) res.residuals_radps[j] = F[j] - (line.K * omega[j] + line.F0);
  const double dof = static_cast<double>(M - 2);
  const double s_res = std::sqrt(line.rss / dof);
  res.residual_std_radps = s_res;

  // --- K -------------------------------------------------------------------
  {
    UncertaintyBudget b;
    b.add(type_a("fit residuals (repeatability and unmodelled nonlinearity)", s_res / std::sqrt(line.Sxx), dof));
    double rel = 0.0;  // Σ |c_j Ω_j| a_j
    for (std::size_t j = 0; j < M; ++j) rel += std::abs(line.weights[j] * omega[j]) * a[j];
    b.add(type_b_rectangular("turntable rate accuracy (systematic over the rates, relative)", rel, line.K));
    res.K_budget = std::move(b);
  }

  // --- nonlinearity ----------------------------------------------------------
  std::size_t p = 0;
  std::size_t q = 0;
  for (std::size_t j = 1; j < M; ++j) {
    if (std::abs(res.residuals_radps[j]) > std::abs(res.residuals_radps[p])) p = j;
    if (std::abs(F[j]) > std::abs(F[q])) q = j;
  }
  const double D = std::abs(F[q]);
  if (!(D > 0.0))
    throw std::invalid_argument("all mean outputs are zero: the terminal did not respond to rotation; "
                                "check the sensitive axis and the data stream");
  const double r_p = res.residuals_radps[p];
  res.nonlinearity_ppm = ratio_to_ppm(std::abs(r_p) / D);
  {
    std::vector<double> grad(M);
    for (std::size_t i = 0; i < M; ++i) {
      const double h_ip = 1.0 / static_cast<double>(M) + (omega[i] - line.mean_x) * (omega[p] - line.mean_x) / line.Sxx;
      double g = sign_of(r_p) * ((i == p ? 1.0 : 0.0) - h_ip) / D;
      if (i == q) g -= std::abs(r_p) / (D * D) * sign_of(F[q]);
      grad[i] = ratio_to_ppm(g);
    }
    UncertaintyBudget b;
    add_type_a_of_means(b, pts, grad, s_res, dof, "the fit residual std");
    double hw_sq = 0.0;
    for (std::size_t i = 0; i < M; ++i) {
      const double h = grad[i] * line.K * omega[i] * a[i];
      hw_sq += h * h;
    }
    b.add(type_b_rectangular("turntable rate accuracy (independent per rate) [ppm]", std::sqrt(hw_sq)));
    res.nonlinearity_budget = std::move(b);
  }

  // --- asymmetry -------------------------------------------------------------
  std::vector<std::size_t> pos_idx;
  std::vector<std::size_t> neg_idx;
  for (std::size_t j = 0; j < M; ++j) {
    if (omega[j] > 0.0) pos_idx.push_back(j);
    if (omega[j] < 0.0) neg_idx.push_back(j);
  }
  auto gather = [&](const std::vector<std::size_t>& idx, const std::vector<double>& v) {
    std::vector<double> out;
    out.reserve(idx.size());
    for (auto j : idx) out.push_back(v[j]);
    return out;
  };
  const std::vector<double> omega_pos = gather(pos_idx, omega);
  const std::vector<double> omega_neg = gather(neg_idx, omega);
  res.asymmetry_ppm = kNaN;
  if (distinct_count(omega_pos) >= 2 && distinct_count(omega_neg) >= 2) {
    const LineFit fp = fit_line(omega_pos, gather(pos_idx, F));
    const LineFit fn = fit_line(omega_neg, gather(neg_idx, F));
    const double Kbar = 0.5 * (fp.K + fn.K);
    if (Kbar != 0.0) {
      const double d = fp.K - fn.K;
      res.asymmetry_ppm = ratio_to_ppm(std::abs(d) / std::abs(Kbar));
      const double common = std::abs(d) * sign_of(Kbar) / (2.0 * Kbar * Kbar);
      const double dy_dKp = ratio_to_ppm(sign_of(d) / std::abs(Kbar) - common);
      const double dy_dKn = ratio_to_ppm(-sign_of(d) / std::abs(Kbar) - common);

      std::vector<double> grad(M, 0.0);
      for (std::size_t k = 0; k < pos_idx.size(); ++k) grad[pos_idx[k]] = dy_dKp * fp.weights[k];
      for (std::size_t k = 0; k < neg_idx.size(); ++k) grad[neg_idx[k]] = dy_dKn * fn.weights[k];

      const double side_dof = static_cast<double>(pos_idx.size() + neg_idx.size()) - 4.0;
      UncertaintyBudget b;
      if (side_dof >= 1.0) {
        add_type_a_of_means(b, pts, grad, std::sqrt((fp.rss + fn.rss) / side_dof), side_dof,
                            "the pooled residual std of the ± fits");
      } else {
        add_type_a_of_means(b, pts, grad, s_res, dof, "the fit residual std");
      }
      double rel_pos = 0.0;
      for (std::size_t k = 0; k < pos_idx.size(); ++k)
        rel_pos += std::abs(fp.weights[k] * omega_pos[k]) * a[pos_idx[k]];
      double rel_neg = 0.0;
      for (std::size_t k = 0; k < neg_idx.size(); ++k)
        rel_neg += std::abs(fn.weights[k] * omega_neg[k]) * a[neg_idx[k]];
      b.add(type_b_rectangular("turntable rate accuracy, positive rates (systematic)", std::abs(fp.K) * rel_pos,
                               dy_dKp));
      b.add(type_b_rectangular("turntable rate accuracy, negative rates (systematic)", std::abs(fn.K) * rel_neg,
                               dy_dKn));
      res.asymmetry_budget = std::move(b);
    }
  }
  return res;
}

}  // namespace navcal::core
