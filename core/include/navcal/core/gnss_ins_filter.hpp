#pragma once
// Loosely coupled GNSS/INS integration: an error-state (indirect) extended Kalman
// filter in feedback form around the ENU strapdown mechanisation (strapdown.hpp),
// for the virtual terminal. Conventions as frames.hpp: navigation frame ENU, body
// x forward, y left, z up, C_b_n = q_b_n.
//
// Error state (15), every error defined as estimate − truth:
//   δr  [0..2]   position error in local ENU metres (east, north, up) at the
//                current position — the filter converts to (φ, λ, h) with the
//                radii of curvature only when it feeds the error back;
//   δv  [3..5]   velocity error, ENU [m/s];
//   ψ   [6..8]   attitude error, small angle in the navigation ("computer") frame:
//                Ĉ_b_n = (I − [ψ×])·C_b_n, so C_b_n = (I + [ψ×])·Ĉ_b_n to first order;
//   δb_g [9..11]  gyro bias error [rad/s]   (b̂_g − b_g),
//   δb_a [12..14] accelerometer bias error [m/s²] (b̂_a − b_a).
// The mechanisation runs on increments with the estimated biases removed:
// Δθ − b̂_g·Δt, Δv − b̂_a·Δt.
//
// Continuous error dynamics, the psi-angle model (Benson 1975) in ENU, with
// f^n = Ĉ_b_n·f_b, ω_in = ω_ie + ω_en, R_M, R_N the radii of curvature + h, g normal gravity:
//   δṙ   = −[ω_en×]·δr + δv
//   δv̇   = diag(−g/R_N, −g/R_M, 2g/√(R_M·R_N))·δr − [(2ω_ie + ω_en)×]·δv + [f^n×]·ψ − Ĉ·δb_a + Ĉ·w_a
//   ψ̇    = −[ω_in×]·ψ + Ĉ·δb_g − Ĉ·w_g
//   δḃ_g = −δb_g/τ_g + w_bg,   δḃ_a = −δb_a/τ_a + w_ba   (τ = 0: random walk, the 1/τ term absent)
// (the diagonal δr term is the gravity error of the computer frame: Schuler
// coupling horizontally, the unstable vertical channel). w_g, w_a are white with
// one-sided PSDs ARW², VRW² per axis; w_bg, w_ba with the bias random-walk
// densities squared. The densities are the same on the three axes, so ĈqĈᵀ = q·I
// and the process noise does not depend on attitude.
//
// Discretisation and rate. The mechanisation runs on every IMU increment; the
// time-varying terms of F (Ĉ and f^n) are averaged over a covariance step of
// `covariance_step_s` (default 0.05 s, i.e. every 10 intervals at 200 Hz) and at
// the end of a step, and always before a measurement update, P is propagated once:
//   Φ = I + F̄T + ½(F̄T)²,   Q_d = Q_c·T + ½(F̄Q_c + Q_cF̄ᵀ)·T² + ⅓F̄Q_cF̄ᵀ·T³,
//   P ← ΦPΦᵀ + Q_d, symmetrised.
// The position-dependent terms (ω_ie, ω_en, g, radii) are taken at the end of the
// step; they change by a negligible amount over it.
//
// Measurements: GNSS antenna position (φ, λ, h) with 1σ per ENU axis and
// optionally ENU velocity with 1σ per axis, the antenna at lever arm l_b from the
// IMU (body frame). With l_n = Ĉ·l_b and ω_ib the bias-corrected body rate:
//   position   z = r̂ + l_n − r_gnss (ENU m),     H = [I  0  [l_n×]  0  0]
//   velocity   z = v̂ + Ĉ(ω_ib×l_b) − ω_in×l_n − v_gnss,
//              H = [0  I  [(Ĉ(ω_ib×l_b))×]  Ĉ[l_b×]  0]
// A fix is applied at the filter's current time; a fix time-tagged up to
// `max_fix_time_offset_s` away is moved there with the predicted antenna velocity.
// The update is in Joseph form, P = (I−KH)P(I−KH)ᵀ + KRKᵀ, symmetrised. Then the
// error is fed back: position and velocity subtracted, attitude corrected by the
// rotation φ = ψ + δθ, where δθ = (−δr_N/R_M, δr_E/R_N, δr_E·tanφ/R_N) turns the
// computer frame into the corrected position's frame (q_b_n ← q(φ) ⊗ q̂_b_n), biases
// subtracted; the strapdown state is replaced (Strapdown::set_state) and the error
// state reset to zero. The covariance is not transformed by the reset (its Jacobian
// differs from I by δθ-sized terms, ~1.6e-7 rad per metre of correction).
//
// Height measurement (update_height): the IMU's ellipsoidal height h_m with 1σ,
// z = ĥ − h_m, H = [e_U 0 0 0 0], with the gain restricted to the vertical
// position and velocity (a partial, Schmidt-type update; Joseph form keeps P
// right for that gain) and the same feedback; it is not a fix (the status and
// seconds_since_fix do not change). The terminal uses it to damp the vertical
// channel during an outage (a height hold; unaided, the vertical error grows
// with the e-folding time √(R/2g) ≈ 10 min). A held height is a constraint on
// the vertical channel, not news about the attitude or the biases: with the
// full gain, the correlations a long outage builds up let each hold correct
// those wrongly (in a test, 3600 s outages drifted about 3× further horizontally).
//
// Not modelled: scale factors, misalignments (absorbed as noise), GNSS latency
// beyond the velocity shift above, innovation gating. No I/O. Not thread-safe.
#include <Eigen/Core>
#include <cstdint>

#include "navcal/core/imu_error_model.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/core/strapdown.hpp"
#include "navcal/core/time.hpp"

namespace navcal::core {

/// Noise model the filter assumes for the IMU (one density per triad, all axes equal).
struct GnssInsNoise {
  double gyro_arw_radpsqrts = 0.0;          ///< angle random walk [rad/√s]
  double accel_vrw_mpspsqrts = 0.0;         ///< velocity random walk [m/s/√s]
  double gyro_bias_rw_radpspsqrts = 0.0;    ///< density driving the gyro bias [rad/s/√s]
  double accel_bias_rw_mps2psqrts = 0.0;    ///< density driving the accelerometer bias [m/s²/√s]
  double gyro_bias_tau_s = 0.0;             ///< Gauss–Markov correlation time [s]; 0 = random walk
  double accel_bias_tau_s = 0.0;            ///< as gyro_bias_tau_s, accelerometer [s]
};

/// Filter noise for an IMU described by a synthesis error model, running at
/// `imu_rate_hz` (> 0): ARW and VRW, plus Table 1's per-sample bias white noise σ
/// as its equivalent density σ·√Δt; the bias is a random walk of density
/// √(K_RW² + 2σ_GM²/τ_GM), which follows the Gauss–Markov drift without pulling
/// the constant bias toward zero. Scale-factor and misalignment terms are ignored.
/// Throws std::invalid_argument for an invalid model or rate.
GnssInsNoise gnss_ins_noise_from(const ImuErrorModel& m, double imu_rate_hz);

/// Initial 1σ of each state group, per axis (all > 0).
struct GnssInsInitialSigma {
  Eigen::Vector3d position_enu_m = Eigen::Vector3d::Constant(5.0);         ///< east, north, up [m]
  Eigen::Vector3d velocity_enu_mps = Eigen::Vector3d::Constant(0.5);       ///< [m/s]
  Eigen::Vector3d attitude_rad = Eigen::Vector3d(0.01, 0.01, 0.05);        ///< ψ about east, north, up [rad]
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Constant(5e-5);       ///< [rad/s] (≈ 10 °/h)
  Eigen::Vector3d accel_bias_mps2 = Eigen::Vector3d::Constant(0.02);       ///< [m/s²] (≈ 2 mg)
};

struct GnssInsConfig {
  GnssInsNoise noise;
  GnssInsInitialSigma initial_sigma;
  /// Initial bias estimates, removed from the increments from the start.
  Eigen::Vector3d initial_gyro_bias_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d initial_accel_bias_mps2 = Eigen::Vector3d::Zero();
  /// IMU → GNSS antenna in the body frame (x forward, y left, z up) [m].
  Eigen::Vector3d lever_arm_b_m = Eigen::Vector3d::Zero();
  /// Longest interval over which the covariance is propagated in one step [s] (> 0).
  double covariance_step_s = 0.05;
  /// The solution is "aided" while the last applied fix is at most this old [s] (> 0).
  double aided_timeout_s = 1.0;
  /// A fix may be time-tagged at most this far from the filter time [s] (≥ 0).
  double max_fix_time_offset_s = 0.05;
  StrapdownOptions strapdown;
};

/// One GNSS fix of the antenna.
struct GnssFix {
  GpsTimeNs t = 0;
  double lat_rad = 0.0;   ///< geodetic latitude, |φ| < π/2
  double lon_rad = 0.0;   ///< longitude
  double height_m = 0.0;  ///< ellipsoidal height
  Eigen::Vector3d sigma_enu_m = Eigen::Vector3d::Constant(1.0);  ///< 1σ east, north, up [m] (> 0)
  bool has_velocity = false;
  Eigen::Vector3d v_enu_mps = Eigen::Vector3d::Zero();              ///< used when has_velocity
  Eigen::Vector3d sigma_v_enu_mps = Eigen::Vector3d::Constant(0.1); ///< 1σ [m/s] (> 0 when has_velocity)
  NavSolution solution = NavSolution::Single;  ///< reported while aided by this fix
};

/// What one measurement update saw.
struct GnssUpdateResult {
  Eigen::Vector3d position_innovation_enu_m = Eigen::Vector3d::Zero();    ///< predicted − measured [m]
  Eigen::Vector3d velocity_innovation_enu_mps = Eigen::Vector3d::Zero();  ///< zero without velocity [m/s]
  double nis = 0.0;    ///< normalised innovation squared zᵀS⁻¹z
  int dimension = 0;   ///< 3 (position), 6 (position and velocity) or 1 (height)
};

enum class GnssInsStatus : std::uint8_t {
  InertialOnly,  ///< no fix within aided_timeout_s (never, or a GNSS outage)
  Aided,         ///< a fix within aided_timeout_s
};

class GnssInsFilter {
 public:
  static constexpr int kStates = 15;
  static constexpr int kPosition = 0, kVelocity = 3, kAttitude = 6, kGyroBias = 9, kAccelBias = 12;
  using Covariance = Eigen::Matrix<double, kStates, kStates>;

  /// Starts from `initial` with the configured initial 1σ. Throws
  /// std::invalid_argument naming the field for an invalid config, and as
  /// Strapdown for an invalid initial state.
  GnssInsFilter(const NavState& initial, const GnssInsConfig& config);

  /// Prediction over one IMU interval ending at `t` of length dt_s (> 0) with raw
  /// increments dtheta_rad (∫ω_ib_b dt) and dv_mps (∫f_ib_b dt); the estimated
  /// biases are removed before the mechanisation. Throws std::invalid_argument.
  void predict(GpsTimeNs t, double dt_s, const Eigen::Vector3d& dtheta_rad, const Eigen::Vector3d& dv_mps);
  void predict(const ImuIncrement& inc) { predict(inc.t, inc.dt_s, inc.dtheta_rad, inc.dv_mps); }

  /// Measurement update with a fix, fed back into the mechanisation and the
  /// biases. Throws std::invalid_argument naming the field for a non-finite or
  /// out-of-range fix, a sigma ≤ 0, or a time tag too far from the filter time.
  GnssUpdateResult update(const GnssFix& fix);

  /// Measurement update with the IMU's height (a height hold or a barometer),
  /// applied at the filter time; not a fix. Throws std::invalid_argument for a
  /// non-finite height or a sigma that is not finite and > 0.
  GnssUpdateResult update_height(double height_m, double sigma_m);

  /// The corrected navigation state (IMU position) at the time of the last increment.
  const NavState& state() const { return ins_.state(); }
  /// Estimated biases, as removed from the increments.
  const Eigen::Vector3d& gyro_bias_radps() const { return gyro_bias_; }
  const Eigen::Vector3d& accel_bias_mps2() const { return accel_bias_; }
  /// Error covariance at the current time (propagated over the pending part of a
  /// covariance step if any; the filter itself is not changed). Units as the states.
  Covariance covariance() const;
  /// The diagonal of covariance() (the variances), at a third of its cost: for
  /// a terminal that reports its 1σ with every output epoch.
  Eigen::Matrix<double, kStates, 1> covariance_diagonal() const;

  GnssInsStatus status() const;
  /// Seconds from the last applied fix to the filter time; +∞ before the first.
  double seconds_since_fix() const;
  /// The state as a record epoch: solution is the last fix's while aided,
  /// NavSolution::InertialOnly otherwise.
  NavEpoch nav_epoch() const;
  const GnssInsConfig& config() const { return config_; }

 private:
  void propagate_covariance();
  /// F, the error dynamics over the pending covariance step.
  Covariance error_dynamics() const;
  /// Φ = I + F·T + (F·T)²/2 over the pending step.
  Covariance transition(const Covariance& F) const;
  /// The diagonal of the continuous process noise Q_c.
  Eigen::Matrix<double, kStates, 1> noise_densities() const;
  Covariance transition_and_noise(Covariance& Qd) const;
  void feed_back(const Eigen::Matrix<double, kStates, 1>& dx);

  GnssInsConfig config_;
  Strapdown ins_;
  Eigen::Vector3d gyro_bias_;
  Eigen::Vector3d accel_bias_;
  Eigen::Vector3d omega_ib_b_radps_ = Eigen::Vector3d::Zero();  // last bias-corrected body rate
  Covariance P_;
  // Sums over the pending covariance step.
  double step_s_ = 0.0;
  Eigen::Matrix3d C_dt_ = Eigen::Matrix3d::Zero();   // Σ Ĉ·Δt
  Eigen::Vector3d f_n_dt_ = Eigen::Vector3d::Zero(); // Σ Ĉ·Δv
  bool has_fix_ = false;
  GpsTimeNs last_fix_t_ = 0;
  NavSolution last_fix_solution_ = NavSolution::Single;
};

}  // namespace navcal::core
