#include "navcal/core/turntable_estimators.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "navcal/core/earth.hpp"

namespace navcal::core {

// Uncertainty models (CoveragePolicy::StudentT95WhenSmall throughout)
// ===================================================================
// All estimators here are linear in the mean outputs of static dwells or
// steady-rate steps, y = Σ_k w_k·F̄_k (+ terms in known inputs), so the GUM law of
// propagation is exact in the F̄_k and first-order in the other inputs.
//
// Type A. Each mean F̄_k carries u_k = s_k/√n_k with ν_k = n_k − 1 from the scatter of
// its own samples; positions are independent, so each is its own component with
// c_k = w_k and Welch–Satterthwaite combines them. This assumes white output noise
// over the dwell; flicker / random-walk noise makes s/√n an underestimate (the bias
// stability analysis, not this one, characterises that).
//
// Type B inputs and sensitivities:
//  * turntable position (heading) ψ_k: ∂ω_b,k/∂ψ = (∂R_up(−ψ)/∂ψ · C_b_plate)ᵀ ω_ie_n,
//    independent per position (table position accuracy), plus an offset common to
//    all headings (the lab's north reference);
//  * latitude φ: ∂ω_ie_n/∂φ = ω_ie·(0, −sin φ, cos φ);
//  * fixture alignment: a small tilt α of the mounting rotates the body axes against
//    the table axis. A horizontal gyro then sees the vertical rate ω_v·α; the gyro's
//    misalignment estimate L_ij absorbs the mounting error one-for-one; an
//    accelerometer at position k sees f_k change by g·δu_k with δu_k ⊥ u_k, so
//    δF̄_i,k = g·S_i·δu_k and Σ over both perpendicular directions of (S_i·e)² is
//    |S_i|² − (S_i·u_k)²;
//  * local gravity: S ∝ 1/g, ∂S_ij/∂g = −S_ij/g; b does not depend on g;
//  * scale factor of the gyro (bias, misalignment are divided by K_i): ∂y/∂K_i = −y/K_i
//    for the misalignment and −F̄/K_i² for the bias term;
//  * turntable rate accuracy: a systematic relative rate error ε scales the input,
//    δ(slope) = −slope·ε (bounded by Σ|c_kΩ_k|a_k as in scale_factor.cpp);
//  * horizontal earth rate left over by a non-integer number of turns (rate steps):
//    per step h_k·cos(θ_k) with the table's phase θ_k at the step start arbitrary,
//    i.e. an arcsine distribution of half-width h_k, u = h_k/√2, independent between
//    steps (a rectangular u = h/√3 would understate it);
//  * output resolution δ (if stated): per reading δ/(2√3), through √Σw_k².
// Nominal K (= 1 ± a) and nominal L (= 0 ± a) enter as rectangular components
// when the record itself does not measure them.

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
const char* const kAxisName[3] = {"X", "Y", "Z"};
const char* const kAxisLower[3] = {"x", "y", "z"};

void check_finite(double v, const std::string& what) {
  if (!std::isfinite(v)) throw std::invalid_argument(what + " is not finite");
}
void check_finite(const Eigen::Vector3d& v, const std::string& what) {
  if (!v.allFinite()) throw std::invalid_argument(what + " has a non-finite component");
}
void check_non_negative(double v, const std::string& what) {
  if (!(v >= 0.0) || !std::isfinite(v))
    throw std::invalid_argument(what + " must be finite and >= 0, got " + std::to_string(v));
}

bool valid_axis_up(AxisUp o) {
  const int v = static_cast<int>(o);
  return v >= 0 && v <= 5;
}

/// R_up(−ψ): plate frame → ENU for table azimuth ψ (clockwise from above).
Eigen::Matrix3d plate_to_enu(double heading_rad) {
  const double c = std::cos(heading_rad);
  const double s = std::sin(heading_rad);
  Eigen::Matrix3d R;
  R << c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0;
  return R;
}
Eigen::Matrix3d plate_to_enu_derivative(double heading_rad) {
  const double c = std::cos(heading_rad);
  const double s = std::sin(heading_rad);
  Eigen::Matrix3d R;
  R << -s, c, 0.0, -c, -s, 0.0, 0.0, 0.0, 0.0;
  return R;
}

double wrap_two_pi(double a) {
  double w = std::fmod(a, 2.0 * kPi);
  if (w < 0.0) w += 2.0 * kPi;
  return w;
}

std::size_t distinct_headings(const std::vector<double>& headings) {
  constexpr double tol = 1e-6;  // rad, far below any table's position accuracy
  std::vector<double> w;
  for (double h : headings) {
    const double x = wrap_two_pi(h);
    const bool seen = std::any_of(w.begin(), w.end(), [x](double y) {
      const double d = std::abs(x - y);
      return std::min(d, 2.0 * kPi - d) < tol;
    });
    if (!seen) w.push_back(x);
  }
  return w.size();
}

UncertaintyComponent scale_factor_component(int axis, const ScaleFactorInput& K, double sensitivity,
                                            const TurntableUncertaintyModel& m) {
  const std::string base = std::string("gyro ") + kAxisName[axis] + " scale factor K";
  if (!K.measured) return type_b_rectangular(base + " (nominal, not measured)", m.nominal_scale_factor_half_width,
                                             sensitivity);
  return UncertaintyComponent{base + " (measured)", std::isinf(K.dof) ? UncertaintyType::B : UncertaintyType::A,
                              Distribution::Normal, K.standard_uncertainty, sensitivity, K.dof};
}

void validate_K(const std::array<ScaleFactorInput, 3>& K) {
  for (int i = 0; i < 3; ++i) {
    const std::string what = std::string("gyro ") + kAxisName[i] + " scale factor";
    if (!(std::abs(K[i].K) > 0.0) || !std::isfinite(K[i].K))
      throw std::invalid_argument(what + " must be finite and non-zero, got " + std::to_string(K[i].K));
    check_non_negative(K[i].standard_uncertainty, what + " standard uncertainty");
    if (!(K[i].dof > 0.0)) throw std::invalid_argument(what + " degrees of freedom must be > 0");
  }
}

}  // namespace

// ---------------------------------------------------------------------------

const Estimate& MisalignmentAngles::at(int i, int j) const {
  return const_cast<MisalignmentAngles*>(this)->at(i, j);
}

Estimate& MisalignmentAngles::at(int i, int j) {
  if (i == 0 && j == 1) return xy;
  if (i == 0 && j == 2) return xz;
  if (i == 1 && j == 0) return yx;
  if (i == 1 && j == 2) return yz;
  if (i == 2 && j == 0) return zx;
  if (i == 2 && j == 1) return zy;
  throw std::invalid_argument("misalignment index (" + std::to_string(i) + ", " + std::to_string(j) +
                              ") is not an off-diagonal pair of 0..2");
}

Eigen::Matrix3d MisalignmentAngles::matrix() const {
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) L(i, j) = at(i, j).value;
  return L;
}

void TurntableUncertaintyModel::validate() const {
  check_non_negative(position_half_width_rad, "uncertainty model: table position half-width");
  check_non_negative(north_half_width_rad, "uncertainty model: north reference half-width");
  check_non_negative(fixture_half_width_rad, "uncertainty model: fixture alignment half-width");
  check_non_negative(latitude_half_width_rad, "uncertainty model: latitude half-width");
  check_non_negative(nominal_scale_factor_half_width, "uncertainty model: nominal scale-factor half-width");
  check_non_negative(nominal_misalignment_half_width_rad, "uncertainty model: nominal misalignment half-width");
  check_non_negative(gyro_resolution_radps, "uncertainty model: gyro resolution");
  check_non_negative(accel_resolution_mps2, "uncertainty model: accelerometer resolution");
  check_non_negative(measured_gravity_standard_uncertainty_mps2, "uncertainty model: measured gravity uncertainty");
  check_non_negative(normal_gravity_half_width_mps2, "uncertainty model: normal gravity half-width");
  // Constructing the estimator validates the rate accuracy's thresholds and values.
  ScaleFactorEstimator check(rate_accuracy);
  (void)check;
}

Eigen::Matrix3d C_b_n_on_table(AxisUp o, double heading_rad) {
  if (!valid_axis_up(o)) throw std::invalid_argument("unknown orientation (not one of +x, -x, +y, -y, +z, -z)");
  check_finite(heading_rad, "table heading");
  return plate_to_enu(heading_rad) * C_b_plate(o);
}

// ---------------------------------------------------------------------------
// 1. Whole turns and repeatability

WholeTurnMean whole_turn_mean(std::span<const TableSample> samples) {
  const std::size_t n_in = samples.size();
  if (n_in < 2)
    throw std::invalid_argument("whole-turn mean needs at least 2 samples, got " + std::to_string(n_in));
  for (std::size_t k = 0; k < n_in; ++k) {
    const std::string where = "whole-turn mean, sample " + std::to_string(k);
    check_finite(samples[k].time_s, where + ": time");
    check_finite(samples[k].rate_radps, where + ": table rate");
    check_finite(samples[k].output, where + ": output");
    if (k > 0 && !(samples[k].time_s > samples[k - 1].time_s))
      throw std::invalid_argument(where + ": time " + std::to_string(samples[k].time_s) +
                                  " s is not after the previous sample's; sort the step and remove duplicates");
  }
  WholeTurnMean r;
  r.sample_interval_s = (samples.back().time_s - samples.front().time_s) / static_cast<double>(n_in - 1);
  double rate_sum = 0.0;
  for (const auto& s : samples) rate_sum += s.rate_radps;
  const double abs_rate = std::abs(rate_sum / static_cast<double>(n_in));
  const double span = static_cast<double>(n_in) * r.sample_interval_s;

  std::size_t n = n_in;
  if (abs_rate > 0.0) {
    const double turns = std::floor(span * abs_rate / (2.0 * kPi) + 1e-9);
    if (turns >= 1.0) {
      const double t_end = turns * 2.0 * kPi / abs_rate - 0.5 * r.sample_interval_s;
      std::size_t count = 0;
      while (count < n_in && samples[count].time_s - samples.front().time_s < t_end) ++count;
      if (count >= 2) {
        n = count;
        r.turns = static_cast<int>(turns);
      }
    }
  }
  r.samples = static_cast<int>(n);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double rsum = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    sum += samples[k].output;
    rsum += samples[k].rate_radps;
  }
  r.mean = sum / static_cast<double>(n);
  r.mean_rate_radps = rsum / static_cast<double>(n);
  Eigen::Vector3d ss = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < n; ++k) ss += (samples[k].output - r.mean).cwiseAbs2();
  r.std_of_mean = (ss / static_cast<double>(n - 1)).cwiseSqrt() / std::sqrt(static_cast<double>(n));
  r.covered_angle_rad = std::abs(r.mean_rate_radps) * static_cast<double>(n) * r.sample_interval_s;
  const double th = r.covered_angle_rad;
  r.uncancelled_fraction = th > 0.0 ? std::min(1.0, std::abs(2.0 * std::sin(0.5 * th) / th)) : 1.0;
  return r;
}

ScaleFactorRepeatability scale_factor_repeatability(std::span<const ScaleFactorResult> runs) {
  const std::size_t n = runs.size();
  if (n < 2)
    throw std::invalid_argument("scale-factor repeatability needs at least 2 runs of the rate sequence, got " +
                                std::to_string(n));
  double sum = 0.0;
  double max_type_b = 0.0;
  for (std::size_t r = 0; r < n; ++r) {
    if (!std::isfinite(runs[r].K) || runs[r].K == 0.0)
      throw std::invalid_argument("scale-factor run " + std::to_string(r) + " (0-based): K is not finite or zero");
    sum += runs[r].K;
    double b2 = 0.0;
    for (const auto& c : runs[r].K_budget.components())
      if (c.type == UncertaintyType::B) b2 += c.contribution() * c.contribution();
    max_type_b = std::max(max_type_b, std::sqrt(b2));
  }
  const double mean = sum / static_cast<double>(n);
  double ss = 0.0;
  for (const auto& r : runs) ss += (r.K - mean) * (r.K - mean);
  const double s = std::sqrt(ss / static_cast<double>(n - 1));
  const double nu = static_cast<double>(n - 1);

  ScaleFactorRepeatability res;
  res.runs = static_cast<int>(n);
  res.mean_K = mean;
  res.std_K = s;
  res.mean_K_estimate.value = mean;
  res.mean_K_estimate.budget.add(type_a("scatter of K over the runs (s/sqrt(n))", s / std::sqrt(static_cast<double>(n)), nu));
  res.mean_K_estimate.budget.add(UncertaintyComponent{"Type B of K (largest over the runs; systematic, not averaged)",
                                                      UncertaintyType::B, Distribution::Normal, max_type_b, 1.0, kInf});
  res.repeatability_ppm.value = ratio_to_ppm(s / std::abs(mean));
  res.repeatability_ppm.budget.add(type_a("uncertainty of the standard deviation of n runs, s/sqrt(2(n-1)) [ppm]",
                                          ratio_to_ppm(s / std::abs(mean)) / std::sqrt(2.0 * nu), nu));
  return res;
}

ScaleFactorInput ScaleFactorInput::from_result(const ScaleFactorResult& r) {
  ScaleFactorInput in;
  in.K = r.K;
  in.standard_uncertainty = r.K_budget.combined_standard_uncertainty();
  in.dof = r.K_budget.effective_degrees_of_freedom();
  in.measured = true;
  return in;
}

ScaleFactorInput ScaleFactorInput::nominal(const TurntableUncertaintyModel& m) {
  ScaleFactorInput in;
  in.K = 1.0;
  in.standard_uncertainty = m.nominal_scale_factor_half_width / std::sqrt(3.0);
  in.dof = kInf;
  in.measured = false;
  return in;
}

// ---------------------------------------------------------------------------
// 2. Four-position bias

GyroBias four_position_gyro_bias(std::span<const StaticPosition> positions, double latitude_rad,
                                 const std::array<ScaleFactorInput, 3>& K,
                                 const std::optional<MisalignmentAngles>& L, const TurntableUncertaintyModel& model) {
  model.validate();
  validate_K(K);
  if (!(std::abs(latitude_rad) <= kPi / 2))
    throw std::invalid_argument("four-position bias: latitude must be finite and within ±90°");
  const std::size_t N = positions.size();
  if (N < 4)
    throw std::invalid_argument("four-position bias needs at least 4 static positions (headings ψ0, +90°, +180°, "
                                "+270°), got " + std::to_string(N));
  const AxisUp o = positions.front().orientation;
  std::vector<double> headings;
  for (const auto& p : positions) {
    const std::string where = "four-position bias, position '" + p.label + "'";
    if (!valid_axis_up(p.orientation)) throw std::invalid_argument(where + ": unknown orientation");
    if (p.orientation != o)
      throw std::invalid_argument(where + ": orientation " + std::string(to_string(p.orientation)) +
                                  " differs from the first position's " + std::string(to_string(o)) +
                                  "; all four positions must share one mounting");
    check_finite(p.heading_rad, where + ": heading");
    check_finite(p.mean_output, where + ": mean output");
    check_finite(p.std_of_mean, where + ": std of mean");
    if ((p.std_of_mean.array() < 0.0).any()) throw std::invalid_argument(where + ": std of mean must be >= 0");
    if (p.samples < 2)
      throw std::invalid_argument(where + ": needs at least 2 samples for a Type A evaluation, got " +
                                  std::to_string(p.samples));
    headings.push_back(p.heading_rad);
  }
  if (distinct_headings(headings) < 4)
    throw std::invalid_argument("four-position bias needs at least 4 distinct table headings, got " +
                                std::to_string(distinct_headings(headings)));

  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  if (L) A += L->matrix();

  const Eigen::Vector3d w_n = earth_rate_enu_radps(latitude_rad);
  const Eigen::Vector3d dw_n_dphi(0.0, -kEarthRate_radps * std::sin(latitude_rad),
                                  kEarthRate_radps * std::cos(latitude_rad));
  const Eigen::Matrix3d Cbp = C_b_plate(o);
  const double Nd = static_cast<double>(N);
  Eigen::Vector3d F_mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d w_mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d dw_dphi = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> dw_dpsi(N);  // ∂ω_b,k/∂ψ_k
  for (std::size_t k = 0; k < N; ++k) {
    const Eigen::Matrix3d C = plate_to_enu(positions[k].heading_rad) * Cbp;
    F_mean += positions[k].mean_output / Nd;
    w_mean += C.transpose() * w_n / Nd;
    dw_dphi += C.transpose() * dw_n_dphi / Nd;
    dw_dpsi[k] = (plate_to_enu_derivative(positions[k].heading_rad) * Cbp).transpose() * w_n;
  }

  GyroBias res;
  res.orientation = o;
  res.positions = static_cast<int>(N);
  res.mean_earth_rate_b_radps = w_mean;
  const int v = vertical_body_axis(o);
  const Eigen::Vector3d Aw = A * w_mean;
  const Eigen::Vector3d Adphi = A * dw_dphi;
  for (int i = 0; i < 3; ++i) {
    Estimate e;
    e.value = F_mean[i] / K[i].K - Aw[i];
    const std::string ax = kAxisName[i];
    for (std::size_t k = 0; k < N; ++k)
      e.budget.add(type_a("repeatability of gyro " + ax + " at position '" + positions[k].label + "'",
                          positions[k].std_of_mean[i], static_cast<double>(positions[k].samples - 1),
                          1.0 / (Nd * K[i].K)));
    if (model.gyro_resolution_radps > 0.0)
      e.budget.add(type_b_resolution("gyro " + ax + " output resolution", model.gyro_resolution_radps,
                                     1.0 / (std::sqrt(Nd) * K[i].K)));
    e.budget.add(scale_factor_component(i, K[i], -F_mean[i] / (K[i].K * K[i].K), model));
    for (int j = 0; j < 3; ++j) {
      if (j == i || w_mean[j] == 0.0) continue;
      const std::string name = std::string("misalignment L_") + kAxisLower[i] + kAxisLower[j] +
                               " times the mean earth rate about " + kAxisName[j];
      if (L) {
        const Estimate& l = L->at(i, j);
        const double nu = l.budget.effective_degrees_of_freedom();
        e.budget.add(UncertaintyComponent{name + " (measured)", std::isinf(nu) ? UncertaintyType::B : UncertaintyType::A,
                                          Distribution::Normal, l.standard_uncertainty(), -w_mean[j], nu});
      } else {
        e.budget.add(type_b_rectangular(name + " (nominal, not measured)", model.nominal_misalignment_half_width_rad,
                                        -w_mean[j]));
      }
    }
    e.budget.add(type_b_rectangular("latitude of the lab", model.latitude_half_width_rad, -Adphi[i]));
    double sq = 0.0;
    double common = 0.0;
    for (std::size_t k = 0; k < N; ++k) {
      const double c = -(A * dw_dpsi[k])[i] / Nd;
      sq += c * c;
      common += c;
    }
    e.budget.add(type_b_rectangular("table position accuracy (independent per position)",
                                    model.position_half_width_rad, std::sqrt(sq)));
    e.budget.add(type_b_rectangular("north reference of the headings (common offset)", model.north_half_width_rad,
                                    common));
    if (i != v)
      e.budget.add(type_b_rectangular("fixture alignment (vertical earth rate through a tilt of the axis)",
                                      model.fixture_half_width_rad, std::abs(w_mean[v])));
    res.bias_radps[static_cast<std::size_t>(i)] = std::move(e);
  }
  return res;
}

// ---------------------------------------------------------------------------
// 3. Misalignment

MisalignmentAngles gyro_misalignment(std::span<const RatePoint> points, const std::array<ScaleFactorInput, 3>& K,
                                     const TurntableUncertaintyModel& model) {
  model.validate();
  validate_K(K);
  std::array<std::vector<const RatePoint*>, 3> by_axis;
  for (const auto& p : points) {
    const std::string where = "misalignment, rate point '" + p.label + "'";
    if (!valid_axis_up(p.orientation)) throw std::invalid_argument(where + ": unknown orientation");
    check_finite(p.input_rate_radps, where + ": input rate");
    check_finite(p.mean_output_radps, where + ": mean output");
    check_finite(p.std_of_mean_radps, where + ": std of mean");
    if ((p.std_of_mean_radps.array() < 0.0).any()) throw std::invalid_argument(where + ": std of mean must be >= 0");
    check_non_negative(p.uncancelled_horizontal_rate_half_width_radps, where + ": uncancelled horizontal rate");
    if (p.samples < 2)
      throw std::invalid_argument(where + ": needs at least 2 samples, got " + std::to_string(p.samples));
    by_axis[static_cast<std::size_t>(vertical_body_axis(p.orientation))].push_back(&p);
  }
  MisalignmentAngles res;
  for (int j = 0; j < 3; ++j) {
    const auto& pts = by_axis[static_cast<std::size_t>(j)];
    std::vector<double> x;
    for (const auto* p : pts) x.push_back(p->input_rate_radps);
    std::vector<double> xs = x;
    std::sort(xs.begin(), xs.end());
    const auto distinct = static_cast<std::size_t>(std::unique(xs.begin(), xs.end()) - xs.begin());
    if (distinct < 2)
      throw std::invalid_argument(std::string("misalignment about ") + kAxisName[j] + " needs rate steps with " +
                                  kAxisLower[j] + " vertical at 2 or more different rates (±Ω), got " +
                                  std::to_string(distinct));
    const std::size_t M = pts.size();
    double mean_x = 0.0;
    for (double v : x) mean_x += v / static_cast<double>(M);
    double Sxx = 0.0;
    for (double v : x) Sxx += (v - mean_x) * (v - mean_x);
    std::vector<double> c(M);
    double rel = 0.0;
    for (std::size_t k = 0; k < M; ++k) {
      c[k] = (x[k] - mean_x) / Sxx;
      rel += std::abs(c[k] * x[k]) * model.rate_accuracy.relative_half_width(x[k]);
    }
    for (int i = 0; i < 3; ++i) {
      if (i == j) continue;
      double slope = 0.0;
      double res_sq = 0.0;
      double h_sq = 0.0;
      for (std::size_t k = 0; k < M; ++k) {
        slope += c[k] * pts[k]->mean_output_radps[i];
        res_sq += c[k] * c[k];
        const double h = c[k] * pts[k]->uncancelled_horizontal_rate_half_width_radps;
        h_sq += h * h;
      }
      Estimate e;
      e.value = slope / K[static_cast<std::size_t>(i)].K;
      const double Ki = K[static_cast<std::size_t>(i)].K;
      const std::string name = std::string("L_") + kAxisLower[i] + kAxisLower[j];
      for (std::size_t k = 0; k < M; ++k)
        e.budget.add(type_a("repeatability of gyro " + std::string(kAxisName[i]) + " at rate point '" + pts[k]->label +
                                "'",
                            pts[k]->std_of_mean_radps[i], static_cast<double>(pts[k]->samples - 1), c[k] / Ki));
      if (model.gyro_resolution_radps > 0.0)
        e.budget.add(type_b_resolution("gyro " + std::string(kAxisName[i]) + " output resolution",
                                       model.gyro_resolution_radps, std::sqrt(res_sq) / Ki));
      e.budget.add(scale_factor_component(i, K[static_cast<std::size_t>(i)], -e.value / Ki, model));
      e.budget.add(type_b_rectangular("turntable rate accuracy (systematic over the rates, relative)", rel,
                                      std::abs(e.value)));
      e.budget.add(type_b_rectangular(std::string("fixture alignment of the ") + kAxisLower[j] + "-vertical mounting",
                                      model.fixture_half_width_rad));
      if (h_sq > 0.0)  // the table's phase at the step start is arbitrary: arcsine, u = h/√2
        e.budget.add(UncertaintyComponent{"horizontal earth rate not cancelled by whole turns (per rate step, arcsine)",
                                          UncertaintyType::B, Distribution::Normal, std::sqrt(h_sq / 2.0), 1.0, kInf});
      res.at(i, j) = std::move(e);
    }
  }
  return res;
}

// ---------------------------------------------------------------------------
// 4. Accelerometers

LocalGravity local_gravity(double latitude_rad, double height_m, std::optional<double> measured_g_mps2,
                           const TurntableUncertaintyModel& model) {
  model.validate();
  if (measured_g_mps2) {
    if (!(*measured_g_mps2 > 9.7 && *measured_g_mps2 < 9.9))
      throw std::invalid_argument("local gravity " + std::to_string(*measured_g_mps2) +
                                  " m/s² is outside 9.7…9.9 m/s²; enter the lab's value in m/s²");
    return {*measured_g_mps2, model.measured_gravity_standard_uncertainty_mps2, true};
  }
  return {normal_gravity_mps2(latitude_rad, height_m), model.normal_gravity_half_width_mps2 / std::sqrt(3.0), false};
}

Eigen::Vector3d up_in_body(AxisUp o) {
  if (!valid_axis_up(o)) throw std::invalid_argument("unknown orientation (not one of +x, -x, +y, -y, +z, -z)");
  return C_b_plate(o).transpose() * Eigen::Vector3d::UnitZ();
}

namespace {

void validate_accel_positions(std::span<const AccelPosition> positions, const LocalGravity& g) {
  if (!(g.g_mps2 > 0.0) || !std::isfinite(g.g_mps2))
    throw std::invalid_argument("accelerometer calibration: local gravity must be finite and > 0");
  check_non_negative(g.standard_uncertainty_mps2, "accelerometer calibration: gravity standard uncertainty");
  for (const auto& p : positions) {
    const std::string where = "accelerometer position '" + p.label + "'";
    check_finite(p.up_b, where + ": up direction");
    if (std::abs(p.up_b.norm() - 1.0) > 1e-6) throw std::invalid_argument(where + ": up direction is not a unit vector");
    check_finite(p.mean_output_mps2, where + ": mean output");
    check_finite(p.std_of_mean_mps2, where + ": std of mean");
    if ((p.std_of_mean_mps2.array() < 0.0).any()) throw std::invalid_argument(where + ": std of mean must be >= 0");
    if (p.samples < 2)
      throw std::invalid_argument(where + ": needs at least 2 samples, got " + std::to_string(p.samples));
  }
}

/// Weights of every parameter over the positions: W[p] (p = 0 bias, 1 + j for S_ij)
/// per axis i; values and budgets as described at the top of this file.
AccelCalibration accel_from_weights(std::span<const AccelPosition> positions, const LocalGravity& g,
                                    const TurntableUncertaintyModel& model,
                                    const std::array<std::array<std::vector<double>, 4>, 3>& W) {
  const std::size_t N = positions.size();
  Eigen::Vector3d b;
  Eigen::Matrix3d S;
  for (int i = 0; i < 3; ++i) {
    for (int p = 0; p < 4; ++p) {
      double v = 0.0;
      for (std::size_t k = 0; k < N; ++k) v += W[i][p][k] * positions[k].mean_output_mps2[i];
      if (p == 0) b[i] = v;
      else S(i, p - 1) = v;
    }
  }
  AccelCalibration res;
  res.g_mps2 = g.g_mps2;
  res.positions = static_cast<int>(N);
  for (std::size_t k = 0; k < N; ++k)
    res.residuals_mps2.push_back(positions[k].mean_output_mps2 - (b + g.g_mps2 * S * positions[k].up_b));

  for (int i = 0; i < 3; ++i) {
    const Eigen::RowVector3d Si = S.row(i);
    for (int p = 0; p < 4; ++p) {
      const auto& w = W[i][p];
      Estimate e;
      e.value = p == 0 ? b[i] : S(i, p - 1);
      double w_sq = 0.0;
      double tilt_sq = 0.0;
      for (std::size_t k = 0; k < N; ++k) {
        if (w[k] == 0.0) continue;
        e.budget.add(type_a("repeatability of accelerometer " + std::string(kAxisName[i]) + " at position '" +
                                positions[k].label + "'",
                            positions[k].std_of_mean_mps2[i], static_cast<double>(positions[k].samples - 1), w[k]));
        w_sq += w[k] * w[k];
        const double along = Si.dot(positions[k].up_b);
        tilt_sq += w[k] * w[k] * std::max(0.0, Si.squaredNorm() - along * along);
      }
      if (model.accel_resolution_mps2 > 0.0)
        e.budget.add(type_b_resolution("accelerometer " + std::string(kAxisName[i]) + " output resolution",
                                       model.accel_resolution_mps2, std::sqrt(w_sq)));
      if (p > 0)
        e.budget.add(UncertaintyComponent{g.measured ? "local gravity (measured)" : "local gravity (WGS-84 normal gravity)",
                                          UncertaintyType::B,
                                          g.measured ? Distribution::Normal : Distribution::Rectangular,
                                          g.standard_uncertainty_mps2, -e.value / g.g_mps2, kInf});
      e.budget.add(type_b_rectangular("fixture alignment (tilt of each position)", model.fixture_half_width_rad,
                                      g.g_mps2 * std::sqrt(tilt_sq)));
      if (p == 0) res.bias_mps2[static_cast<std::size_t>(i)] = std::move(e);
      else if (p - 1 == i) res.scale_factor[static_cast<std::size_t>(i)] = std::move(e);
      else res.misalignment.at(i, p - 1) = std::move(e);
    }
  }
  return res;
}

}  // namespace

AccelCalibration accel_six_position(std::span<const AccelPosition> positions, const LocalGravity& g,
                                    const TurntableUncertaintyModel& model) {
  model.validate();
  validate_accel_positions(positions, g);
  const double cos_tol = std::cos(deg_to_rad(1.0));
  // slot[2*axis + (0 for +, 1 for −)] = position index
  std::array<int, 6> slot;
  slot.fill(-1);
  const char* const dir_name[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
  for (std::size_t k = 0; k < positions.size(); ++k) {
    const Eigen::Vector3d& u = positions[k].up_b;
    int axis = -1;
    for (int a = 0; a < 3; ++a)
      if (std::abs(u[a]) >= cos_tol) axis = a;
    if (axis < 0)
      throw std::invalid_argument("six-position: position '" + positions[k].label +
                                  "' is not within 1° of a body axis up or down; use the 12-parameter fit");
    const int s = 2 * axis + (u[axis] > 0.0 ? 0 : 1);
    if (slot[static_cast<std::size_t>(s)] >= 0)
      throw std::invalid_argument("six-position: two positions with " + std::string(dir_name[s]) + " up ('" +
                                  positions[static_cast<std::size_t>(slot[static_cast<std::size_t>(s)])].label +
                                  "' and '" + positions[k].label + "'); keep one or use the 12-parameter fit");
    slot[static_cast<std::size_t>(s)] = static_cast<int>(k);
  }
  for (int s = 0; s < 6; ++s)
    if (slot[static_cast<std::size_t>(s)] < 0)
      throw std::invalid_argument("six-position: no position with " + std::string(dir_name[s]) +
                                  " up; the six-position formulas need ±x, ±y, ±z");
  const std::size_t N = positions.size();
  std::array<std::array<std::vector<double>, 4>, 3> W;
  for (int i = 0; i < 3; ++i) {
    for (int p = 0; p < 4; ++p) W[i][p].assign(N, 0.0);
    const auto plus_i = static_cast<std::size_t>(slot[static_cast<std::size_t>(2 * i)]);
    const auto minus_i = static_cast<std::size_t>(slot[static_cast<std::size_t>(2 * i + 1)]);
    W[i][0][plus_i] = 0.5;
    W[i][0][minus_i] = 0.5;
    for (int j = 0; j < 3; ++j) {
      const auto plus_j = static_cast<std::size_t>(slot[static_cast<std::size_t>(2 * j)]);
      const auto minus_j = static_cast<std::size_t>(slot[static_cast<std::size_t>(2 * j + 1)]);
      // f_i(±j) = b_i + S_ij·g·(±1)·|u_j|; divide by the actual projection so a
      // position a fraction of a degree off the axis is still weighted correctly.
      W[i][1 + j][plus_j] = 1.0 / (g.g_mps2 * (std::abs(positions[plus_j].up_b[j]) + std::abs(positions[minus_j].up_b[j])));
      W[i][1 + j][minus_j] = -W[i][1 + j][plus_j];
    }
  }
  return accel_from_weights(positions, g, model, W);
}

AccelCalibration accel_twelve_parameter_fit(std::span<const AccelPosition> positions, const LocalGravity& g,
                                            const TurntableUncertaintyModel& model) {
  model.validate();
  validate_accel_positions(positions, g);
  const std::size_t N = positions.size();
  if (N < 4)
    throw std::invalid_argument("12-parameter accelerometer fit needs at least 4 positions, got " + std::to_string(N));
  Eigen::MatrixXd A(static_cast<Eigen::Index>(N), 4);
  for (std::size_t k = 0; k < N; ++k) {
    const auto r = static_cast<Eigen::Index>(k);
    A(r, 0) = 1.0;
    A.block<1, 3>(r, 1) = g.g_mps2 * positions[k].up_b.transpose();
  }
  // Rank check on the column-scaled design (1 and g·u have different units).
  Eigen::MatrixXd As = A;
  As.rightCols(3) /= g.g_mps2;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(As);
  const auto sv = svd.singularValues();
  if (!(sv(3) > 1e-6 * sv(0)))
    throw std::invalid_argument("12-parameter accelerometer fit: the " + std::to_string(N) +
                                " positions do not determine bias, scale factor and misalignment (the up "
                                "directions must not lie in one plane through the mean, e.g. +x, -x, +y, +z); "
                                "add positions with the missing axis up or down");
  const Eigen::MatrixXd Wm = (A.transpose() * A).ldlt().solve(A.transpose());  // 4×N
  std::array<std::array<std::vector<double>, 4>, 3> W;
  for (int i = 0; i < 3; ++i)
    for (int p = 0; p < 4; ++p) {
      W[i][p].resize(N);
      for (std::size_t k = 0; k < N; ++k) W[i][p][k] = Wm(p, static_cast<Eigen::Index>(k));
    }
  return accel_from_weights(positions, g, model, W);
}

}  // namespace navcal::core
