#include "navcal/drivers/emulators/terminal_navigator.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/units.hpp"

namespace navcal::drivers::emulators {

std::string_view to_string(TerminalNavMode m) {
  switch (m) {
    case TerminalNavMode::Aligning: return "ALIGNING";
    case TerminalNavMode::Inertial: return "INERTIAL";
    case TerminalNavMode::Gnss: return "GNSS";
    case TerminalNavMode::Rtk: return "RTK";
  }
  return "ALIGNING";
}

core::ImuErrorModel tactical_imu_model() {
  core::ImuErrorModel m;
  m.gyro.bias_radps = Eigen::Vector3d::Constant(core::dph_to_radps(1.0));
  m.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(0.1);
  m.gyro_noise.bias_instability_sigma = core::dph_to_radps(0.3);
  m.gyro_noise.bias_instability_tau_s = 600.0;
  constexpr double mg = 1e-3 * core::kStandardGravity_mps2;
  m.accel.bias_mps2 = Eigen::Vector3d::Constant(0.3 * mg);
  m.accel.vrw_mpspsqrts = 0.03 / 60.0;
  m.accel_noise.bias_instability_sigma = 0.05 * mg;
  m.accel_noise.bias_instability_tau_s = 600.0;
  return m;
}

void validate(const TerminalNavConfig& c) {
  const auto bad = [](const std::string& what) { throw std::invalid_argument("terminal navigation: " + what); };
  try {
    core::validate(c.filter_imu);
  } catch (const std::invalid_argument& e) {
    bad(std::string("filter IMU model: ") + e.what());
  }
  if (!c.lever_arm_b_m.allFinite() || !(c.lever_arm_b_m.norm() <= 100.0))
    bad("lever arm must be finite and at most 100 m long");
  if (!(c.level_s > 0.0 && c.level_s <= 600.0)) bad("level_s must be within (0, 600] s");
  if (!(c.gyrocompass_s >= c.level_s && c.gyrocompass_s <= 3600.0)) bad("gyrocompass_s must be within [level_s, 3600] s");
  if (!(c.heading_speed_mps > 0.0 && c.heading_speed_mps < 1000.0)) bad("heading_speed_mps must be within (0, 1000) m/s");
  if (!(c.height_hold_sigma_m >= 0.0 && c.height_hold_sigma_m <= 10000.0))
    bad("height_hold_sigma_m must be 0 (off) or within (0, 10000] m");
  if (!(c.height_hold_interval_s > 0.0 && c.height_hold_interval_s <= 60.0))
    bad("height_hold_interval_s must be within (0, 60] s");
  if (!(std::abs(c.fallback_lat_rad) < core::kPi / 2)) bad("fallback latitude must be within ±90° (exclusive)");
  if (!std::isfinite(c.fallback_lon_rad)) bad("fallback longitude must be finite");
  if (!(c.fallback_height_m > -12000.0 && c.fallback_height_m < 100000.0)) bad("fallback height must be within −12000…100000 m");
}

std::pair<core::ImuIncrement, core::ImuIncrement> split_increment(const core::ImuIncrement& inc, core::GpsTimeNs t_split) {
  const double before_s = inc.dt_s - static_cast<double>(inc.t - t_split) * 1e-9;
  const double a = std::clamp(before_s / inc.dt_s, 0.0, 1.0);
  core::ImuIncrement first = inc, second = inc;
  first.t = t_split;
  first.dt_s = before_s;
  first.dtheta_rad = a * inc.dtheta_rad;
  first.dv_mps = a * inc.dv_mps;
  second.dt_s = inc.dt_s - before_s;
  second.dtheta_rad = inc.dtheta_rad - first.dtheta_rad;
  second.dv_mps = inc.dv_mps - first.dv_mps;
  return {first, second};
}

namespace {

constexpr double kBlock_s = 1.0;
constexpr double kStaticRate_radps = core::dps_to_radps(0.1);
constexpr double kStaticForce_mps2 = 0.1;
constexpr double kStaticTilt_rad = 2e-3;
constexpr double kStaticSpeed_mps = 0.5;

struct Sums {
  Eigen::Vector3d dtheta = Eigen::Vector3d::Zero();
  Eigen::Vector3d dv = Eigen::Vector3d::Zero();
  double dt = 0.0;
  void add(const core::ImuIncrement& inc) {
    dtheta += inc.dtheta_rad;
    dv += inc.dv_mps;
    dt += inc.dt_s;
  }
  void clear() { *this = Sums{}; }
};

/// C_b_n from the body-frame coordinates of "up" and "north" (orthonormalised).
Eigen::Matrix3d C_b_n_from_up_north(const Eigen::Vector3d& up_b, const Eigen::Vector3d& north_b) {
  const Eigen::Vector3d u = up_b.normalized();
  const Eigen::Vector3d n = (north_b - north_b.dot(u) * u).normalized();
  const Eigen::Vector3d e = n.cross(u);
  Eigen::Matrix3d C;  // rows: the nav axes in body coordinates → v_n = C·v_b
  C.row(0) = e.transpose();
  C.row(1) = n.transpose();
  C.row(2) = u.transpose();
  return C;
}

/// C_b_n from the body-frame "up" and the heading of body x.
Eigen::Matrix3d C_b_n_from_up_heading(const Eigen::Vector3d& up_b, double heading_rad) {
  const Eigen::Vector3d u = up_b.normalized();
  Eigen::Vector3d fwd = Eigen::Vector3d::UnitX() - u.x() * u;  // body x, horizontal part
  if (fwd.norm() < 1e-6) fwd = Eigen::Vector3d::UnitY() - u.y() * u;  // pointing straight up: any azimuth reference
  fwd.normalize();
  const Eigen::Vector3d left = u.cross(fwd);
  // forward = sinψ·E + cosψ·N, left = −cosψ·E + sinψ·N  ⇒  N = cosψ·fwd + sinψ·left.
  return C_b_n_from_up_north(u, std::cos(heading_rad) * fwd + std::sin(heading_rad) * left);
}

}  // namespace

struct TerminalNavigator::Impl {
  explicit Impl(TerminalNavConfig c) : cfg((validate(c), std::move(c))) {}

  const TerminalNavConfig cfg;

  enum class Phase : std::uint8_t { Level, Heading, Navigating } phase = Phase::Level;
  bool have_time = false;
  core::GpsTimeNs t = 0;
  Sums all;      ///< every increment since the start (rate estimate)
  long increments = 0;
  Sums level;    ///< the levelling interval
  Eigen::Vector3d up_b0 = Eigen::Vector3d::UnitZ();  ///< body up at the end of levelling
  Eigen::Quaterniond q_rel = Eigen::Quaterniond::Identity();  ///< body now → body at the end of levelling
  Sums window, block;  ///< gyrocompass window and its current 1-s block
  std::optional<GnssObservation> last_fix;
  std::optional<core::GnssInsFilter> filter;
  double hold_height_m = 0.0;              ///< the height the hold keeps (after the last fix)
  std::optional<core::GpsTimeNs> last_hold;  ///< time of the last hold measurement in this outage
  std::uint64_t applied = 0, refused = 0, stale = 0, refused_imu = 0;

  void reset() {
    phase = Phase::Level;
    have_time = false;
    all.clear();
    increments = 0;
    level.clear();
    up_b0 = Eigen::Vector3d::UnitZ();
    q_rel = Eigen::Quaterniond::Identity();
    window.clear();
    block.clear();
    last_fix.reset();
    filter.reset();
  }

  double imu_rate_hz() const { return all.dt > 0 ? static_cast<double>(increments) / all.dt : 200.0; }

  void add_imu(const core::ImuIncrement& inc) {
    if (!(inc.dt_s > 0.0) || !std::isfinite(inc.dt_s) || !inc.dtheta_rad.allFinite() || !inc.dv_mps.allFinite()) {
      ++refused_imu;
      return;
    }
    if (have_time && inc.t <= t) {
      ++stale;
      return;
    }
    if (phase == Phase::Navigating) {
      try {
        filter->predict(inc);
      } catch (const std::invalid_argument&) {
        ++refused_imu;
        return;
      }
      t = inc.t;
      hold_height();
      return;
    }
    have_time = true;
    t = inc.t;
    all.add(inc);
    ++increments;
    if (phase == Phase::Level) {
      level.add(inc);
      if (level.dt >= cfg.level_s - 1e-9) {
        up_b0 = level.dv.normalized();
        q_rel = Eigen::Quaterniond::Identity();
        phase = Phase::Heading;
      }
    } else {
      q_rel = (q_rel * core::quaternion_from_rotation_vector(inc.dtheta_rad)).normalized();
    }
    add_to_gyrocompass(inc);
  }

  void add_to_gyrocompass(const core::ImuIncrement& inc) {
    block.add(inc);
    if (block.dt < kBlock_s - 1e-9) return;
    const Eigen::Vector3d f_blk = block.dv / block.dt, w_blk = block.dtheta / block.dt;
    bool still = w_blk.norm() < kStaticRate_radps;
    if (still && window.dt > 0) {
      const Eigen::Vector3d f_win = window.dv / window.dt;
      still = std::abs(f_blk.norm() - f_win.norm()) < kStaticForce_mps2 &&
              std::acos(std::clamp(f_blk.normalized().dot(f_win.normalized()), -1.0, 1.0)) < kStaticTilt_rad;
    }
    if (still && last_fix && last_fix->fix.has_velocity &&
        std::abs(static_cast<double>(last_fix->fix.t - t)) * 1e-9 < 2.0 &&
        last_fix->fix.v_enu_mps.norm() > kStaticSpeed_mps)
      still = false;
    if (!still) {
      window.clear();
      block.clear();
      return;
    }
    window.dtheta += block.dtheta;
    window.dv += block.dv;
    window.dt += block.dt;
    block.clear();
    if (phase == Phase::Heading && window.dt >= cfg.gyrocompass_s - 1e-9) gyrocompass();
  }

  void gyrocompass() {
    const Eigen::Vector3d up = window.dv.normalized();
    const Eigen::Vector3d w = window.dtheta / window.dt;
    const Eigen::Vector3d w_h = w - w.dot(up) * up;
    if (w_h.norm() < 1e-7) return;  // near a pole, or a dead gyro: keep waiting
    const Eigen::Matrix3d C = C_b_n_from_up_north(up, w_h);
    core::NavState s;
    s.t = t;
    s.q_b_n = Eigen::Quaterniond(C).normalized();
    core::GnssInsInitialSigma sig;
    const bool recent_fix = last_fix && std::abs(static_cast<double>(t - last_fix->fix.t)) * 1e-9 <= 0.05;
    if (last_fix) {
      place_at_fix(s, last_fix->fix, C);
      s.v_enu_mps.setZero();
      sig.position_enu_m = (recent_fix ? 10.0 : 1.0) * last_fix->fix.sigma_enu_m.cwiseMax(0.01);
    } else {
      s.lat_rad = cfg.fallback_lat_rad;
      s.lon_rad = core::wrap_pi(cfg.fallback_lon_rad);
      s.height_m = cfg.fallback_height_m;
      sig.position_enu_m.setConstant(100.0);
    }
    sig.velocity_enu_mps.setConstant(0.05);
    // Heading 1σ: gyro bias and noise over the window against the horizontal earth rate.
    const auto& g = cfg.filter_imu.gyro;
    const double gyro_err = std::hypot(g.bias_radps.cwiseAbs().maxCoeff(), g.arw_radpsqrts / std::sqrt(window.dt));
    const double horiz = core::kEarthRate_radps * std::cos(s.lat_rad);
    sig.attitude_rad = Eigen::Vector3d(2e-3, 2e-3, std::clamp(gyro_err / std::max(horiz, 1e-9), 0.01, 0.5));
    start_filter(s, sig);
    if (recent_fix) apply(last_fix->fix);
  }

  /// IMU position from an antenna fix, moved to the IMU epoch with the fix velocity.
  void place_at_fix(core::NavState& s, const core::GnssFix& fix, const Eigen::Matrix3d& C_b_n) const {
    const Eigen::Vector3d v = fix.has_velocity ? fix.v_enu_mps : Eigen::Vector3d::Zero();
    const Eigen::Vector3d d_enu = v * (static_cast<double>(t - fix.t) * 1e-9) - C_b_n * cfg.lever_arm_b_m;
    const auto r = core::radii_of_curvature(fix.lat_rad);
    s.lat_rad = fix.lat_rad + d_enu.y() / (r.meridian_m + fix.height_m);
    s.lon_rad = core::wrap_pi(fix.lon_rad + d_enu.x() / ((r.prime_vertical_m + fix.height_m) * std::cos(fix.lat_rad)));
    s.height_m = fix.height_m + d_enu.z();
    s.v_enu_mps = v;
  }

  void hold_height() {
    if (!(cfg.height_hold_sigma_m > 0.0) || filter->status() != core::GnssInsStatus::InertialOnly) {
      last_hold.reset();
      return;
    }
    const auto interval = static_cast<core::GpsTimeNs>(cfg.height_hold_interval_s * 1e9);
    if (last_hold && t - *last_hold < interval) return;
    try {
      filter->update_height(hold_height_m, cfg.height_hold_sigma_m);
    } catch (const std::invalid_argument&) {
      // A covariance that cannot take the measurement: the hold is skipped this time.
    }
    last_hold = t;
  }

  void start_filter(const core::NavState& s, const core::GnssInsInitialSigma& sig) {
    core::GnssInsConfig fc;
    fc.noise = core::gnss_ins_noise_from(cfg.filter_imu, imu_rate_hz());
    fc.initial_sigma = sig;
    fc.initial_sigma.gyro_bias_radps.setConstant(std::max(cfg.filter_imu.gyro.bias_radps.cwiseAbs().maxCoeff(), core::dph_to_radps(0.05)));
    fc.initial_sigma.accel_bias_mps2.setConstant(std::max(cfg.filter_imu.accel.bias_mps2.cwiseAbs().maxCoeff(), 1e-5));
    fc.lever_arm_b_m = cfg.lever_arm_b_m;
    filter.emplace(s, fc);
    hold_height_m = s.height_m;
    last_hold.reset();
    phase = Phase::Navigating;
  }

  void add_gnss(const GnssObservation& obs) {
    const core::GnssFix& fix = obs.fix;
    if (!(std::abs(fix.lat_rad) < core::kPi / 2) || !std::isfinite(fix.lon_rad) || !std::isfinite(fix.height_m) ||
        !(fix.sigma_enu_m.minCoeff() > 0.0) || !fix.sigma_enu_m.allFinite() || (fix.has_velocity && !fix.v_enu_mps.allFinite())) {
      ++refused;
      return;
    }
    if (phase == Phase::Navigating) {
      apply(fix);
      return;
    }
    last_fix = obs;
    if (phase != Phase::Heading || !fix.has_velocity) return;
    const double speed = std::hypot(fix.v_enu_mps.x(), fix.v_enu_mps.y());
    if (!(speed > cfg.heading_speed_mps)) return;
    // GNSS course = heading (land vehicle, no side-slip), level carried by the gyros.
    const Eigen::Vector3d up_now = q_rel.conjugate() * up_b0;
    const double heading = core::wrap_two_pi(std::atan2(fix.v_enu_mps.x(), fix.v_enu_mps.y()));
    const Eigen::Matrix3d C = C_b_n_from_up_heading(up_now, heading);
    core::NavState s;
    s.t = t;
    s.q_b_n = Eigen::Quaterniond(C).normalized();
    place_at_fix(s, fix, C);
    // A weak prior at the fix, then the fix as the first measurement: the
    // filter is aided (and reports the fix's solution type) from the start.
    core::GnssInsInitialSigma sig;
    sig.position_enu_m = 10.0 * fix.sigma_enu_m;
    sig.velocity_enu_mps = (10.0 * fix.sigma_v_enu_mps).cwiseMax(0.1);
    // Level: the accelerometer bias over g and the gyro drift since levelling;
    // heading: side-slip and the velocity noise across the track.
    sig.attitude_rad = Eigen::Vector3d(5e-3, 5e-3, std::clamp(0.02 + fix.sigma_v_enu_mps.maxCoeff() / speed, 0.02, 0.5));
    start_filter(s, sig);
    apply(fix);
  }

  void apply(const core::GnssFix& fix) {
    try {
      filter->update(fix);
      hold_height_m = filter->state().height_m;
      ++applied;
    } catch (const std::invalid_argument&) {
      ++refused;
    }
  }

  TerminalNavMode mode() const {
    if (phase != Phase::Navigating) return TerminalNavMode::Aligning;
    if (filter->status() == core::GnssInsStatus::InertialOnly) return TerminalNavMode::Inertial;
    const core::NavSolution s = filter->nav_epoch().solution;
    return s == core::NavSolution::RtkFixed || s == core::NavSolution::RtkFloat ? TerminalNavMode::Rtk : TerminalNavMode::Gnss;
  }

  TerminalNavOutput output(bool with_sigmas) const {
    TerminalNavOutput o;
    o.mode = mode();
    if (phase != Phase::Navigating) {
      o.epoch.t = t;
      o.epoch.solution = core::NavSolution::None;
      if (last_fix) {
        o.epoch.satellites = last_fix->satellites;
        o.epoch.pdop = last_fix->pdop;
      }
      return o;
    }
    o.epoch = filter->nav_epoch();
    if (last_fix) {
      o.epoch.satellites = o.mode == TerminalNavMode::Inertial ? 0 : last_fix->satellites;
      o.epoch.pdop = last_fix->pdop;
    }
    o.seconds_since_fix = filter->seconds_since_fix();
    if (!with_sigmas) return o;
    const auto P = filter->covariance_diagonal();
    for (int i = 0; i < 3; ++i) {
      o.sigma_position_enu_m[i] = std::sqrt(std::max(0.0, P(core::GnssInsFilter::kPosition + i)));
      o.sigma_velocity_enu_mps[i] = std::sqrt(std::max(0.0, P(core::GnssInsFilter::kVelocity + i)));
      o.sigma_attitude_rad[i] = std::sqrt(std::max(0.0, P(core::GnssInsFilter::kAttitude + i)));
    }
    return o;
  }
};

TerminalNavigator::TerminalNavigator(TerminalNavConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}
TerminalNavigator::~TerminalNavigator() = default;
TerminalNavigator::TerminalNavigator(TerminalNavigator&&) noexcept = default;
TerminalNavigator& TerminalNavigator::operator=(TerminalNavigator&&) noexcept = default;

void TerminalNavigator::reset() { impl_->reset(); }
void TerminalNavigator::add_imu(const core::ImuIncrement& inc) { impl_->add_imu(inc); }
void TerminalNavigator::add_gnss(const GnssObservation& obs) {
  impl_->add_gnss(obs);
  if (impl_->phase == Impl::Phase::Navigating) impl_->last_fix = obs;
}
TerminalNavMode TerminalNavigator::mode() const { return impl_->mode(); }
TerminalNavOutput TerminalNavigator::output(bool with_sigmas) const { return impl_->output(with_sigmas); }
std::optional<core::GpsTimeNs> TerminalNavigator::time() const {
  if (impl_->phase == Impl::Phase::Navigating) return impl_->t;
  return impl_->have_time ? std::optional<core::GpsTimeNs>(impl_->t) : std::nullopt;
}
const core::GnssInsFilter* TerminalNavigator::filter() const { return impl_->filter ? &*impl_->filter : nullptr; }
std::uint64_t TerminalNavigator::fixes_applied() const { return impl_->applied; }
std::uint64_t TerminalNavigator::fixes_refused() const { return impl_->refused; }
std::uint64_t TerminalNavigator::stale_increments() const { return impl_->stale; }
std::uint64_t TerminalNavigator::refused_increments() const { return impl_->refused_imu; }

}  // namespace navcal::drivers::emulators
