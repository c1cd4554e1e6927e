#pragma once
// Turntable estimators of SPEC §7.2.2–7.2.4 and the accelerometer six-position /
// 12-parameter calibration: the building blocks that `analyze_turntable`
// (turntable_analysis.hpp) assembles from a raw record. No I/O; SI and radians.
//
// Conventions (navcal's, stated once for every function below)
// ============================================================
// Frames. Body b = the terminal's X, Y, Z; navigation n = local ENU. The plate
// frame at table azimuth 0 is ENU (orientation.hpp, C_b_plate). The table azimuth
// ψ ("heading_rad") is measured clockwise seen from above, so at azimuth ψ the
// plate's own Y axis points to the ENU direction (sin ψ, cos ψ, 0), i.e. for +z
// up ψ = 0 means X east, Y north and ψ = 90° means X south, Y east:
//     C_b_n(o, ψ) = R_up(−ψ) · C_b_plate(o),
//     R_up(−ψ) = [cos ψ  sin ψ  0; −sin ψ  cos ψ  0; 0 0 1].
// Table rate ω_t ("rate_radps") is right-handed about local up (positive =
// counter-clockwise from above, the opposite sense to the azimuth).
//
// Gyro model (imu_error_model.hpp):  F = K·[(I + L)·ω + B] + n,  K = diag(K_i),
// L_ij (i ≠ j) couples rotation about body axis j into gyro i, B is the
// input-equivalent bias [rad/s]. ω = ω_ib_b = C_b_n^T·(ω_ie_n + ω_t·e_up).
//
// Accelerometer model (SPEC "Accelerometers", the formulas
// b_i = [f_i(+i) + f_i(−i)]/2, K_i = [f_i(+i) − f_i(−i)]/(2g),
// M_ij = [f_i(+j) − f_i(−j)]/(2g) taken literally):
//     f_out = b + S·f + n,   S = diag(K) + M  (M has a zero diagonal),
// with f = C_b_n^T·(0, 0, g) the specific force of a level, static plate, b the
// bias in output units [m/s²] and M_ij the output coupling of axis j into
// accelerometer i. Note the difference from the gyro: M_ij is not divided by K_i
// (M_ij = K_i·L'_ij in the gyro's form; the two differ by |K_i − 1|·|M_ij|,
// ≈ 1e-7 for typical terminals, and navcal follows the specification's formula).
//
// Every Estimate carries its UncertaintyBudget in the unit of its value
// (rad/s, rad, m/s², or dimensionless for K), CoveragePolicy::StudentT95WhenSmall.
// The uncertainty model of each estimator is written out at its declaration and,
// with the derivations, at the top of turntable_estimators.cpp.
#include <Eigen/Core>
#include <array>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "navcal/core/orientation.hpp"
#include "navcal/core/scale_factor.hpp"
#include "navcal/core/uncertainty.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {

/// A value with its uncertainty budget (same unit as the value).
struct Estimate {
  double value = std::numeric_limits<double>::quiet_NaN();
  UncertaintyBudget budget;
  double standard_uncertainty() const { return budget.combined_standard_uncertainty(); }  ///< u_c
  double expanded_uncertainty() const { return budget.expanded_uncertainty(); }          ///< U
};

/// The six off-diagonal coupling terms, named by (output axis i, input axis j):
/// `yx` is L_yx (rotation / force along X seen by sensor Y).
struct MisalignmentAngles {
  Estimate yx, zx, xy, zy, xz, yz;
  /// (i, j) with i ≠ j in 0..2; throws std::invalid_argument for i == j.
  const Estimate& at(int i, int j) const;
  Estimate& at(int i, int j);
  /// The matrix of values with a zero diagonal.
  Eigen::Matrix3d matrix() const;
};

/// Configurable Type B inputs of the turntable estimators. Every default is the
/// SPEC §6 figure where the specification gives one; replace them with the
/// lab's certificate values. Half-widths are of rectangular distributions.
struct TurntableUncertaintyModel {
  /// Turntable rate accuracy (SPEC §6.3.1.2 c), used by the scale factor and misalignment.
  TurntableRateAccuracy rate_accuracy = TurntableRateAccuracy::specification_default();
  /// Table position accuracy ±3″ (SPEC §6), independent at each static position.
  double position_half_width_rad = arcsec_to_rad(3.0);
  /// The lab's true-north reference: an offset common to all headings (not in
  /// the specification; navcal's default, a per-lab value).
  double north_half_width_rad = arcsec_to_rad(10.0);
  /// Fixture perpendicularity < 5″ (SPEC §6): the terminal's axes vs the table
  /// axis, per mounting and per tilt direction.
  double fixture_half_width_rad = arcsec_to_rad(5.0);
  /// Latitude of the lab (geodetic); 1″ ≈ 31 m.
  double latitude_half_width_rad = arcsec_to_rad(1.0);
  /// Used when a gyro's K is not measured in the same record: K = 1 ± this
  /// (SPEC §5 typical (20–200)e-6; the default covers it five-fold).
  double nominal_scale_factor_half_width = 1e-3;
  /// Used when L is not measured in the same record: L = 0 ± this (SPEC §5's upper end 0.1°).
  double nominal_misalignment_half_width_rad = deg_to_rad(0.1);
  /// Output resolution of one reading; 0 = not stated (no component).
  double gyro_resolution_radps = 0.0;
  double accel_resolution_mps2 = 0.0;
  /// Standard uncertainty of a measured local g (the lab's gravity survey; 1 mGal default).
  double measured_gravity_standard_uncertainty_mps2 = 1e-5;
  /// Half-width of WGS-84 normal gravity as an estimate of local g (gravity
  /// anomalies; 100 mGal covers most sites outside high mountains).
  double normal_gravity_half_width_mps2 = 1e-3;

  /// Throws std::invalid_argument when any value is negative or non-finite.
  void validate() const;
};

/// Body-to-ENU rotation of a terminal mounted with `o` up at table azimuth ψ (see top).
Eigen::Matrix3d C_b_n_on_table(AxisUp o, double heading_rad);

// ---------------------------------------------------------------------------
// 1. Whole-turn averaging and scale-factor repeatability (SPEC §7.2.2 practice)

/// One sample of a steady-rate step.
struct TableSample {
  double time_s;              ///< time tag [s], strictly increasing
  double rate_radps;          ///< table rate about the vertical [rad/s]
  Eigen::Vector3d output;     ///< sensor output (any unit; averaged per component)
};

struct WholeTurnMean {
  Eigen::Vector3d mean;          ///< mean output over the samples used
  Eigen::Vector3d std_of_mean;   ///< s(ddof = 1)/√n per component
  int samples = 0;               ///< n, the samples used (a prefix of the input)
  int turns = 0;                 ///< whole table turns covered (0: less than one turn)
  double mean_rate_radps = 0.0;  ///< mean table rate over the samples used
  double sample_interval_s = 0.0;///< Δt = (t_last − t_first)/(N − 1) of the input
  double covered_angle_rad = 0.0;///< Θ = |ω̄|·n·Δt, the table angle the used samples represent
  /// Bound on |mean of a·cos(ψ(t) + phase)| over the used samples, per unit amplitude a,
  /// for unknown phase: |2 sin(Θ/2)/Θ| (1 for Θ = 0). Multiply by the horizontal
  /// earth rate ω_ie·cos φ to bound what the whole-turn average failed to cancel.
  double uncancelled_fraction = 1.0;
};

/// Mean output over the largest whole number of table turns from the first sample.
/// Each sample stands for the interval Δt after it, so n samples span n·Δt; n is
/// chosen so that n·Δt is closest to N·2π/|ω̄| with N = ⌊(N_in·Δt)·|ω̄|/2π⌋ (a
/// rounding within Δt/2). With |ω̄|·span below one turn (or ω̄ = 0) all samples are
/// used and `turns` = 0. Needs ≥ 2 samples with finite, strictly increasing times.
WholeTurnMean whole_turn_mean(std::span<const TableSample> samples);

/// Scale factor repeated over several runs (power cycles, SPEC §7.2.2 practice).
///   K̄ = mean of the runs' K;  s_K = std(ddof = 1);  repeatability = s_K/K̄ [ppm].
/// Budgets:
///  * mean_K: Type A s_K/√n (ν = n − 1); Type B the largest of the runs' Type B
///    contributions to u(K) combined (the turntable rate accuracy is systematic and
///    does not average down over runs).
///  * repeatability [ppm]: Type A u(s) = s/√(2(n − 1)) (GUM E.4.3, normal
///    populations), ν = n − 1, scaled by 10⁶/K̄. Reliable for n ≳ 10; with three runs
///    the relative uncertainty of s is 50 % and the interval is only indicative.
struct ScaleFactorRepeatability {
  int runs = 0;
  double mean_K = 0.0;
  double std_K = 0.0;
  Estimate mean_K_estimate;     ///< value = mean_K
  Estimate repeatability_ppm;   ///< value = s_K/K̄·10⁶
};
/// Needs ≥ 2 runs with finite K; throws std::invalid_argument otherwise.
ScaleFactorRepeatability scale_factor_repeatability(std::span<const ScaleFactorResult> runs);

// ---------------------------------------------------------------------------
// Scale factor as an input to the bias and misalignment estimators.

struct ScaleFactorInput {
  double K = 1.0;
  double standard_uncertainty = 0.0;  ///< u(K)
  double dof = std::numeric_limits<double>::infinity();
  bool measured = false;              ///< false: a nominal value (Type B)
  /// From a fit: u = u_c(K), ν = ν_eff.
  static ScaleFactorInput from_result(const ScaleFactorResult& r);
  /// Not measured: K = 1, rectangular half-width from the model.
  static ScaleFactorInput nominal(const TurntableUncertaintyModel& m);
};

// ---------------------------------------------------------------------------
// 2. Gyro four-position bias (SPEC §7.2.3)

/// Mean output of one static dwell.
struct StaticPosition {
  std::string label;              ///< step name, used in budget component names
  AxisUp orientation;
  double heading_rad;             ///< table azimuth ψ (see top)
  Eigen::Vector3d mean_output;    ///< F̄ (gyro [rad/s] or accel [m/s²])
  Eigen::Vector3d std_of_mean;    ///< s/√n per component
  int samples;                    ///< n ≥ 2
};

struct GyroBias {
  std::array<Estimate, 3> bias_radps;       ///< B_x, B_y, B_z (input-equivalent)
  Eigen::Vector3d mean_earth_rate_b_radps;  ///< ω̄_b = mean over positions of C_b_n^T ω_ie_n, removed
  AxisUp orientation = AxisUp::PlusZ;
  int positions = 0;
};

/// B = K⁻¹·mean_k(F̄_k) − (I + L)·ω̄_b, ω̄_b = mean_k C_b_n(o, ψ_k)^T ω_ie_n(φ).
/// For four headings 90° apart the horizontal earth rate cancels and this is
/// SPEC §7.2.3's B_x = ΣF̄_x/(4K_x), B_z = ΣF̄_z/(4K_z) ∓ ω_ie sin φ, plus the
/// correction −L_iv·ω̄_v of the vertical earth rate coupled into a horizontal gyro
/// (≈ 0.01 °/h at L = 1 mrad, which the draft's formula omits).
/// Needs ≥ 4 positions, one orientation, ≥ 4 distinct headings (mod 2π).
/// `L`: the measured misalignment, or nullopt for L = 0 ± nominal half-width.
/// Budget of B_i:
///  * Type A per position k: u = std_of_mean_i,k, ν = n_k − 1, c = 1/(N·K_i)
///    (white output noise assumed: correlated noise makes s/√n too small);
///  * output resolution (when stated): δ/(2√3)·√N/(N K_i);
///  * scale factor: c = −mean F̄_i/K_i², u(K_i) (ν of the fit, or rectangular nominal);
///  * misalignment L_ij, j ≠ i: c = −ω̄_j, u(L_ij) (measured) or rectangular nominal;
///  * latitude: c = −[(I + L)·∂ω̄_b/∂φ]_i, rectangular;
///  * table position, independent per position: c = √Σ_k c_k², c_k = −[(I+L)∂ω_b,k/∂ψ_k]_i/N;
///  * north reference, common: c = Σ_k c_k (≈ 0 for headings 90° apart);
///  * fixture tilt for the horizontal axes: a vertical earth rate ω̄_v seen through a
///    tilt of the axis, c = |ω̄_v|.
GyroBias four_position_gyro_bias(std::span<const StaticPosition> positions, double latitude_rad,
                                 const std::array<ScaleFactorInput, 3>& K,
                                 const std::optional<MisalignmentAngles>& L,
                                 const TurntableUncertaintyModel& model = {});

// ---------------------------------------------------------------------------
// 3. Gyro misalignment (SPEC §7.2.4)

/// Mean output at one steady table rate.
struct RatePoint {
  std::string label;
  AxisUp orientation;
  /// Ω, the true rate about the vertical body axis, signed along that body axis:
  /// s·(ω_t + ω_ie sin φ), s = vertical_sign(orientation).
  double input_rate_radps;
  Eigen::Vector3d mean_output_radps;   ///< F̄ over whole turns
  Eigen::Vector3d std_of_mean_radps;
  int samples;                         ///< n ≥ 2
  /// Half-width of the horizontal earth rate the average failed to cancel on the
  /// two horizontal gyros (ω_ie cos φ · WholeTurnMean::uncancelled_fraction).
  double uncancelled_horizontal_rate_half_width_radps = 0.0;
};

/// L_ij = slope of F̄_i against Ω over the points with axis j vertical, divided by
/// K_i (SPEC §7.2.4: [F̄_i(+Ω) − F̄_i(−Ω)]/(2K_iΩ) for one ± pair). Needs, for every
/// axis j, points with ≥ 2 distinct Ω. Budget of L_ij, with c_k = (Ω_k − Ω̄)/S_ΩΩ:
///  * Type A per point: u = std_of_mean_i,k, ν = n_k − 1, c = c_k/K_i;
///  * output resolution (when stated): c = √Σc_k²/K_i;
///  * scale factor K_i: c = −L_ij/K_i;
///  * turntable rate accuracy, systematic over the rates: |L_ij|·Σ|c_k Ω_k| a_k, rectangular;
///  * fixture alignment: the mounting error of the vertical axis adds to L_ij
///    one-for-one (rectangular, fixture half-width);
///  * uncancelled horizontal earth rate, independent per point, arcsine (arbitrary
///    table phase at the step start): u = √(Σ(c_k h_k)²/2).
MisalignmentAngles gyro_misalignment(std::span<const RatePoint> points, const std::array<ScaleFactorInput, 3>& K,
                                     const TurntableUncertaintyModel& model = {});

// ---------------------------------------------------------------------------
// 4. Accelerometer six-position and 12-parameter fit

/// Local gravity with its standard uncertainty.
struct LocalGravity {
  double g_mps2;
  double standard_uncertainty_mps2;
  bool measured;  ///< true: the lab's value; false: WGS-84 normal gravity
};
/// The given g (measured) or normal_gravity_mps2(latitude, height), with the
/// model's uncertainty (normal: rectangular half-width/√3). A measured g outside
/// 9.7…9.9 m/s² is refused (a unit mistake: Gal, g units).
LocalGravity local_gravity(double latitude_rad, double height_m, std::optional<double> measured_g_mps2,
                           const TurntableUncertaintyModel& model = {});

/// Mean accelerometer output of one static, level position.
struct AccelPosition {
  std::string label;
  Eigen::Vector3d up_b;          ///< unit vector of local up in body axes (f = g·up_b)
  Eigen::Vector3d mean_output_mps2;
  Eigen::Vector3d std_of_mean_mps2;
  int samples;                   ///< n ≥ 2
};
/// up_b for a level plate: C_b_n_on_table(o, ψ)^T·(0, 0, 1) = C_b_plate(o)^T·e_z.
Eigen::Vector3d up_in_body(AxisUp o);

struct AccelCalibration {
  std::array<Estimate, 3> bias_mps2;      ///< b_i
  std::array<Estimate, 3> scale_factor;   ///< K_i (dimensionless, ≈ 1)
  MisalignmentAngles misalignment;        ///< M_ij [rad ≈ dimensionless coupling]
  double g_mps2 = 0.0;
  int positions = 0;
  /// Per position (input order): F̄ − (b + S·g·up_b). For the six-position formulas
  /// the ±i positions of axis i fit exactly; the others show b's difference from
  /// the mean over the six.
  std::vector<Eigen::Vector3d> residuals_mps2;
};

/// SPEC six-position formulas. Needs one position for each of ±x, ±y, ±z up
/// (|up_b·e_i| ≥ cos 1° picks the position); more than one per direction is an error.
/// Each result is a linear combination Σ_k w_k F̄_i,k of the position means:
/// b_i: w = ½ at ±i; K_i and M_ij: w = ±1/(2g) at ±j. Budget per result:
///  * Type A per position used: u = std_of_mean, ν = n − 1, c = w_k;
///  * output resolution (when stated): c = √Σw_k²;
///  * local g: c = −value/g for K and M (b does not depend on g);
///  * fixture alignment: a tilt θ of the mounting at position k changes f_k by
///    g·θ perpendicular to up; per position and per perpendicular direction e
///    rectangular: c = g·√Σ_k w_k²[(S_i·e1_k)² + (S_i·e2_k)²] (≈ K_i·a/√6 for M_ij;
///    the cos θ effect on K and b is of second order, ~1e-10, and omitted).
AccelCalibration accel_six_position(std::span<const AccelPosition> positions, const LocalGravity& g,
                                    const TurntableUncertaintyModel& model = {});

/// 12-parameter least squares per axis i: F̄_i,k = b_i + g·Σ_j S_ij up_b,k,j over
/// N ≥ 4 positions whose rows [1, up_bᵀ] have rank 4 (e.g. four of the six
/// directions spanning all three axes, or the six, or tilted positions). The
/// estimates are Σ_k W_pk F̄_i,k with W = (AᵀA)⁻¹Aᵀ; the budget is the same as for
/// the six-position formulas with these weights. With the six directions the
/// scale factors and misalignments equal the six-position ones; the biases are
/// the mean over all six positions instead of over ±i.
AccelCalibration accel_twelve_parameter_fit(std::span<const AccelPosition> positions, const LocalGravity& g,
                                            const TurntableUncertaintyModel& model = {});

inline constexpr const char* kTurntableEstimatorsVersion = "turntable_estimators/1";

}  // namespace navcal::core
