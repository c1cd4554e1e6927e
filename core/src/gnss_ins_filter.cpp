#include "navcal/core/gnss_ins_filter.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {

namespace {

using Vector15d = Eigen::Matrix<double, GnssInsFilter::kStates, 1>;
using Covariance = GnssInsFilter::Covariance;

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("gnss/ins filter: " + what); }

void require_non_negative(double x, const char* name) {
  if (!std::isfinite(x) || x < 0.0) fail(std::string(name) + " must be finite and ≥ 0 (got " + std::to_string(x) + ")");
}

void require_positive(double x, const char* name) {
  if (!std::isfinite(x) || !(x > 0.0)) fail(std::string(name) + " must be finite and > 0 (got " + std::to_string(x) + ")");
}

void require_positive(const Eigen::Vector3d& v, const char* name) {
  if (!v.allFinite() || !(v.minCoeff() > 0.0)) fail(std::string(name) + " must be finite and > 0 on every axis");
}

void require_finite(const Eigen::Vector3d& v, const char* name) {
  if (!v.allFinite()) fail(std::string(name) + " must be finite");
}

void validate(const GnssInsConfig& c) {
  require_non_negative(c.noise.gyro_arw_radpsqrts, "noise.gyro_arw_radpsqrts");
  require_non_negative(c.noise.accel_vrw_mpspsqrts, "noise.accel_vrw_mpspsqrts");
  require_non_negative(c.noise.gyro_bias_rw_radpspsqrts, "noise.gyro_bias_rw_radpspsqrts");
  require_non_negative(c.noise.accel_bias_rw_mps2psqrts, "noise.accel_bias_rw_mps2psqrts");
  require_non_negative(c.noise.gyro_bias_tau_s, "noise.gyro_bias_tau_s");
  require_non_negative(c.noise.accel_bias_tau_s, "noise.accel_bias_tau_s");
  require_positive(c.initial_sigma.position_enu_m, "initial_sigma.position_enu_m");
  require_positive(c.initial_sigma.velocity_enu_mps, "initial_sigma.velocity_enu_mps");
  require_positive(c.initial_sigma.attitude_rad, "initial_sigma.attitude_rad");
  require_positive(c.initial_sigma.gyro_bias_radps, "initial_sigma.gyro_bias_radps");
  require_positive(c.initial_sigma.accel_bias_mps2, "initial_sigma.accel_bias_mps2");
  require_finite(c.initial_gyro_bias_radps, "initial_gyro_bias_radps");
  require_finite(c.initial_accel_bias_mps2, "initial_accel_bias_mps2");
  require_finite(c.lever_arm_b_m, "lever_arm_b_m");
  require_positive(c.covariance_step_s, "covariance_step_s");
  require_positive(c.aided_timeout_s, "aided_timeout_s");
  require_non_negative(c.max_fix_time_offset_s, "max_fix_time_offset_s");
}

const GnssInsConfig& validated(const GnssInsConfig& c) {
  validate(c);
  return c;
}

void validate(const GnssFix& f) {
  if (!std::isfinite(f.lat_rad) || !(std::abs(f.lat_rad) < kPi / 2))
    fail("fix.lat_rad must be finite with |latitude| < 90° (got " + std::to_string(f.lat_rad) + ")");
  if (!std::isfinite(f.lon_rad)) fail("fix.lon_rad must be finite");
  if (!std::isfinite(f.height_m)) fail("fix.height_m must be finite");
  require_positive(f.sigma_enu_m, "fix.sigma_enu_m");
  if (f.has_velocity) {
    require_finite(f.v_enu_mps, "fix.v_enu_mps");
    require_positive(f.sigma_v_enu_mps, "fix.sigma_v_enu_mps");
  }
}

/// Joseph-form update of P with the M measurements z (predicted − measured),
/// design H and variances r; returns the error estimate K·z and writes the NIS.
template <int M>
Vector15d joseph_update(Covariance& P, const Eigen::Matrix<double, M, 1>& z,
                        const Eigen::Matrix<double, M, GnssInsFilter::kStates>& H,
                        const Eigen::Matrix<double, M, 1>& r, double& nis) {
  using MatMM = Eigen::Matrix<double, M, M>;
  const Eigen::Matrix<double, GnssInsFilter::kStates, M> PHt = P * H.transpose();
  MatMM S = H * PHt;
  S.diagonal() += r;
  const Eigen::LLT<MatMM> llt(S);
  if (llt.info() != Eigen::Success) fail("innovation covariance is not positive definite");
  // K = P·Hᵀ·S⁻¹  ⇔  S·Kᵀ = H·P.
  const Eigen::Matrix<double, GnssInsFilter::kStates, M> K = llt.solve(PHt.transpose()).transpose();
  nis = z.dot(llt.solve(z));
  Covariance A = -K * H;
  A.diagonal().array() += 1.0;
  const Eigen::Matrix<double, GnssInsFilter::kStates, M> KR = K * r.asDiagonal();
  Covariance Pn = A * P * A.transpose() + KR * K.transpose();
  P = 0.5 * (Pn + Pn.transpose());
  return K * z;
}

}  // namespace

GnssInsNoise gnss_ins_noise_from(const ImuErrorModel& m, double imu_rate_hz) {
  validate(m);
  require_positive(imu_rate_hz, "imu_rate_hz");
  const double dt = 1.0 / imu_rate_hz;
  auto bias_drive = [](const SensorNoiseModel& n) {
    double q = n.random_walk * n.random_walk;
    if (n.bias_instability_sigma > 0.0)
      q += 2.0 * n.bias_instability_sigma * n.bias_instability_sigma / n.bias_instability_tau_s;
    return std::sqrt(q);
  };
  GnssInsNoise n;
  n.gyro_arw_radpsqrts = std::sqrt(m.gyro.arw_radpsqrts * m.gyro.arw_radpsqrts +
                                   m.gyro_noise.bias_white_sigma * m.gyro_noise.bias_white_sigma * dt);
  n.accel_vrw_mpspsqrts = std::sqrt(m.accel.vrw_mpspsqrts * m.accel.vrw_mpspsqrts +
                                    m.accel_noise.bias_white_sigma * m.accel_noise.bias_white_sigma * dt);
  n.gyro_bias_rw_radpspsqrts = bias_drive(m.gyro_noise);
  n.accel_bias_rw_mps2psqrts = bias_drive(m.accel_noise);
  return n;
}

GnssInsFilter::GnssInsFilter(const NavState& initial, const GnssInsConfig& config)
    : config_(validated(config)),
      ins_(initial, config.strapdown),
      gyro_bias_(config.initial_gyro_bias_radps),
      accel_bias_(config.initial_accel_bias_mps2) {
  Vector15d sigma;
  sigma << config.initial_sigma.position_enu_m, config.initial_sigma.velocity_enu_mps, config.initial_sigma.attitude_rad,
      config.initial_sigma.gyro_bias_radps, config.initial_sigma.accel_bias_mps2;
  P_ = sigma.array().square().matrix().asDiagonal();
}

void GnssInsFilter::predict(GpsTimeNs t, double dt_s, const Eigen::Vector3d& dtheta_rad, const Eigen::Vector3d& dv_mps) {
  if (!std::isfinite(dt_s) || !(dt_s > 0.0)) fail("predict dt_s must be finite and > 0 (got " + std::to_string(dt_s) + ")");
  require_finite(dtheta_rad, "predict dtheta_rad");
  require_finite(dv_mps, "predict dv_mps");
  const Eigen::Vector3d dtheta = dtheta_rad - gyro_bias_ * dt_s;
  const Eigen::Vector3d dv = dv_mps - accel_bias_ * dt_s;
  ins_.update(t, dt_s, dtheta, dv);
  omega_ib_b_radps_ = dtheta / dt_s;

  const Eigen::Matrix3d C = ins_.state().q_b_n.toRotationMatrix();
  C_dt_ += C * dt_s;
  f_n_dt_ += C * dv;
  step_s_ += dt_s;
  // The small slack keeps a step of N equal intervals from waiting for an (N+1)th
  // because of rounding in the sum.
  if (step_s_ >= config_.covariance_step_s * (1.0 - 1e-9)) propagate_covariance();
}

Covariance GnssInsFilter::error_dynamics() const {
  const double T = step_s_;
  const Eigen::Matrix3d C = C_dt_ / T;      // mean attitude over the step
  const Eigen::Vector3d f_n = f_n_dt_ / T;  // mean specific force in ENU
  const NavState& s = ins_.state();
  const RadiiOfCurvature r = radii_of_curvature(s.lat_rad);
  const double Rm = r.meridian_m + s.height_m, Rn = r.prime_vertical_m + s.height_m;
  const Eigen::Vector3d w_ie = earth_rate_enu_radps(s.lat_rad);
  const Eigen::Vector3d w_en = omega_en_n_radps(s.lat_rad, s.height_m, s.v_enu_mps);
  const double g = normal_gravity_mps2(s.lat_rad, s.height_m);

  Covariance F = Covariance::Zero();
  F.block<3, 3>(kPosition, kPosition) = -skew(w_en);
  F.block<3, 3>(kPosition, kVelocity).setIdentity();
  F(kVelocity + 0, kPosition + 0) = -g / Rn;
  F(kVelocity + 1, kPosition + 1) = -g / Rm;
  F(kVelocity + 2, kPosition + 2) = 2.0 * g / std::sqrt(Rm * Rn);
  F.block<3, 3>(kVelocity, kVelocity) = -skew(2.0 * w_ie + w_en);
  F.block<3, 3>(kVelocity, kAttitude) = skew(f_n);
  F.block<3, 3>(kVelocity, kAccelBias) = -C;
  F.block<3, 3>(kAttitude, kAttitude) = -skew(w_ie + w_en);
  F.block<3, 3>(kAttitude, kGyroBias) = C;
  const GnssInsNoise& n = config_.noise;
  if (n.gyro_bias_tau_s > 0.0)
    F.block<3, 3>(kGyroBias, kGyroBias).diagonal().setConstant(-1.0 / n.gyro_bias_tau_s);
  if (n.accel_bias_tau_s > 0.0)
    F.block<3, 3>(kAccelBias, kAccelBias).diagonal().setConstant(-1.0 / n.accel_bias_tau_s);
  return F;
}

Vector15d GnssInsFilter::noise_densities() const {
  // Q_c is diagonal: the white-noise densities are equal on the three axes, so
  // Ĉ·q·I·Ĉᵀ = q·I in the navigation frame.
  const GnssInsNoise& n = config_.noise;
  Vector15d q = Vector15d::Zero();
  q.segment<3>(kVelocity).setConstant(n.accel_vrw_mpspsqrts * n.accel_vrw_mpspsqrts);
  q.segment<3>(kAttitude).setConstant(n.gyro_arw_radpsqrts * n.gyro_arw_radpsqrts);
  q.segment<3>(kGyroBias).setConstant(n.gyro_bias_rw_radpspsqrts * n.gyro_bias_rw_radpspsqrts);
  q.segment<3>(kAccelBias).setConstant(n.accel_bias_rw_mps2psqrts * n.accel_bias_rw_mps2psqrts);
  return q;
}

Covariance GnssInsFilter::transition(const Covariance& F) const {
  const Covariance FT = F * step_s_;
  Covariance Phi = FT + 0.5 * (FT * FT);
  Phi.diagonal().array() += 1.0;
  return Phi;
}

Covariance GnssInsFilter::transition_and_noise(Covariance& Qd) const {
  const double T = step_s_;
  const Covariance F = error_dynamics();
  const Vector15d q = noise_densities();
  const Covariance FQ = F * q.asDiagonal();  // F·Q_c
  Qd = FQ * (0.5 * T * T);
  Qd += Qd.transpose().eval();
  Qd += (FQ * F.transpose()) * (T * T * T / 3.0);
  Qd.diagonal() += q * T;
  return transition(F);
}

void GnssInsFilter::propagate_covariance() {
  if (!(step_s_ > 0.0)) return;
  Covariance Qd;
  const Covariance Phi = transition_and_noise(Qd);
  const Covariance Pn = Phi * P_ * Phi.transpose() + Qd;
  P_ = 0.5 * (Pn + Pn.transpose());
  step_s_ = 0.0;
  C_dt_.setZero();
  f_n_dt_.setZero();
}

Vector15d GnssInsFilter::covariance_diagonal() const {
  if (!(step_s_ > 0.0)) return P_.diagonal();
  // diag(Φ·P·Φᵀ + Q_d) without the full products: row i of Φ·P dotted with
  // row i of Φ, and Q_d's diagonal term by term (the expression of
  // transition_and_noise: F_ii·q_i·T² + Σ_k F_ik²·q_k·T³/3 + q_i·T).
  const double T = step_s_;
  const Covariance F = error_dynamics();
  const Covariance Phi = transition(F);
  const Vector15d q = noise_densities();
  Vector15d d = (Phi * P_).cwiseProduct(Phi).rowwise().sum();
  d += F.diagonal().cwiseProduct(q) * (T * T);
  d += F.cwiseAbs2() * q * (T * T * T / 3.0);
  d += q * T;
  return d;
}

Covariance GnssInsFilter::covariance() const {
  if (!(step_s_ > 0.0)) return P_;
  Covariance Qd;
  const Covariance Phi = transition_and_noise(Qd);
  const Covariance Pn = Phi * P_ * Phi.transpose() + Qd;
  return 0.5 * (Pn + Pn.transpose());
}

GnssUpdateResult GnssInsFilter::update(const GnssFix& fix) {
  validate(fix);
  const NavState& s = ins_.state();
  const double lag_s = seconds_between(fix.t, s.t);  // > 0: the fix is older than the state
  if (!(std::abs(lag_s) <= config_.max_fix_time_offset_s))
    fail("fix.t is " + std::to_string(lag_s) + " s from the filter time (fix before state > 0); at most "
         "max_fix_time_offset_s = " + std::to_string(config_.max_fix_time_offset_s) + " s is allowed");
  propagate_covariance();

  const RadiiOfCurvature r = radii_of_curvature(s.lat_rad);
  const double Rm = r.meridian_m + s.height_m, Rn = r.prime_vertical_m + s.height_m;
  const double cos_lat = std::cos(s.lat_rad);
  const Eigen::Matrix3d C = s.q_b_n.toRotationMatrix();
  const Eigen::Vector3d& l_b = config_.lever_arm_b_m;
  const Eigen::Vector3d l_n = C * l_b;
  const Eigen::Vector3d w_in = earth_rate_enu_radps(s.lat_rad) + omega_en_n_radps(s.lat_rad, s.height_m, s.v_enu_mps);
  const Eigen::Vector3d rot_lever_n = C * omega_ib_b_radps_.cross(l_b);
  const Eigen::Vector3d v_ant = s.v_enu_mps + rot_lever_n - w_in.cross(l_n);

  // Predicted antenna position − fix, in ENU metres at the IMU position, moved to the fix time.
  Eigen::Vector3d z_pos(wrap_pi(s.lon_rad - fix.lon_rad) * Rn * cos_lat + l_n.x(),
                        (s.lat_rad - fix.lat_rad) * Rm + l_n.y(), s.height_m - fix.height_m + l_n.z());
  z_pos -= v_ant * lag_s;

  GnssUpdateResult result;
  result.position_innovation_enu_m = z_pos;
  Vector15d dx;
  if (fix.has_velocity) {
    const Eigen::Vector3d z_vel = v_ant - fix.v_enu_mps;
    result.velocity_innovation_enu_mps = z_vel;
    Eigen::Matrix<double, 6, 1> z, rv;
    z << z_pos, z_vel;
    rv << fix.sigma_enu_m.array().square().matrix(), fix.sigma_v_enu_mps.array().square().matrix();
    Eigen::Matrix<double, 6, kStates> H = Eigen::Matrix<double, 6, kStates>::Zero();
    H.block<3, 3>(0, kPosition).setIdentity();
    H.block<3, 3>(0, kAttitude) = skew(l_n);
    H.block<3, 3>(3, kVelocity).setIdentity();
    H.block<3, 3>(3, kAttitude) = skew(rot_lever_n);
    H.block<3, 3>(3, kGyroBias) = C * skew(l_b);
    dx = joseph_update<6>(P_, z, H, rv, result.nis);
    result.dimension = 6;
  } else {
    const Eigen::Vector3d rv = fix.sigma_enu_m.array().square().matrix();
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, kPosition).setIdentity();
    H.block<3, 3>(0, kAttitude) = skew(l_n);
    dx = joseph_update<3>(P_, z_pos, H, rv, result.nis);
    result.dimension = 3;
  }
  feed_back(dx);
  has_fix_ = true;
  last_fix_t_ = fix.t;
  last_fix_solution_ = fix.solution;
  return result;
}

GnssUpdateResult GnssInsFilter::update_height(double height_m, double sigma_m) {
  if (!std::isfinite(height_m)) fail("height measurement must be finite");
  require_positive(sigma_m, "height sigma_m");
  propagate_covariance();
  constexpr int kUp = kPosition + 2, kVelUp = kVelocity + 2;
  const double z = ins_.state().height_m - height_m, r = sigma_m * sigma_m;
  const double S = P_(kUp, kUp) + r;
  // The optimal gain P·Hᵀ/S restricted to the vertical position and velocity;
  // Joseph form keeps P right for that gain.
  Vector15d K = Vector15d::Zero();
  K(kUp) = P_(kUp, kUp) / S;
  K(kVelUp) = P_(kVelUp, kUp) / S;
  Covariance A = Covariance::Identity();
  A.col(kUp) -= K;
  const Covariance Pn = A * P_ * A.transpose() + (K * r) * K.transpose();
  P_ = 0.5 * (Pn + Pn.transpose());
  GnssUpdateResult result;
  result.position_innovation_enu_m = {0.0, 0.0, z};
  result.nis = z * z / S;
  result.dimension = 1;
  feed_back(K * z);
  return result;
}

void GnssInsFilter::feed_back(const Vector15d& dx) {
  NavState s = ins_.state();
  const RadiiOfCurvature r = radii_of_curvature(s.lat_rad);
  const double Rm = r.meridian_m + s.height_m, Rn = r.prime_vertical_m + s.height_m;
  const Eigen::Vector3d dr = dx.segment<3>(kPosition);
  // Rotation of the navigation frame from the computer (estimated) position to the
  // corrected one, and the attitude error relative to the corrected frame.
  const Eigen::Vector3d dtheta_n(-dr.y() / Rm, dr.x() / Rn, dr.x() * std::tan(s.lat_rad) / Rn);
  const Eigen::Vector3d phi = dx.segment<3>(kAttitude) + dtheta_n;
  s.lon_rad = wrap_pi(s.lon_rad - dr.x() / (Rn * std::cos(s.lat_rad)));
  s.lat_rad -= dr.y() / Rm;
  s.height_m -= dr.z();
  s.v_enu_mps -= dx.segment<3>(kVelocity);
  s.q_b_n = (quaternion_from_rotation_vector(phi) * s.q_b_n).normalized();
  gyro_bias_ -= dx.segment<3>(kGyroBias);
  accel_bias_ -= dx.segment<3>(kAccelBias);
  ins_.set_state(s);
}

double GnssInsFilter::seconds_since_fix() const {
  if (!has_fix_) return std::numeric_limits<double>::infinity();
  return seconds_between(last_fix_t_, ins_.state().t);
}

GnssInsStatus GnssInsFilter::status() const {
  return seconds_since_fix() <= config_.aided_timeout_s ? GnssInsStatus::Aided : GnssInsStatus::InertialOnly;
}

NavEpoch GnssInsFilter::nav_epoch() const {
  NavEpoch e = to_nav_epoch(ins_.state());
  e.solution = status() == GnssInsStatus::Aided ? last_fix_solution_ : NavSolution::InertialOnly;
  return e;
}

}  // namespace navcal::core
