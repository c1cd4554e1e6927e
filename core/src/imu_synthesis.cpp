#include "navcal/core/imu_synthesis.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace navcal::core {

namespace {

// Standard normal deviates by the ziggurat method (Marsaglia & Tsang 2000,
// "The Ziggurat Method for Generating Random Variables", J. Stat. Softw. 5(8)),
// 128 layers of equal area v with the base layer's right edge at r, two deviates
// per 64-bit output of the engine (32 bits each: 7 index bits, 1 sign bit, 24
// bits of uniform — the deviates sit on a grid of ≤ 2.3e-7, far finer than any
// sensor's quantisation). Written here rather than std::normal_distribution so
// the stream is the same on every standard library, and fast.
class Ziggurat {
 public:
  Ziggurat() {
    const auto f = [](double x) { return std::exp(-0.5 * x * x); };
    x_[0] = kV / f(kR);  // width of the base strip's rectangle-equivalent
    x_[1] = kR;
    for (int i = 1; i < 127; ++i) x_[i + 1] = std::sqrt(-2.0 * std::log(kV / x_[i] + f(x_[i])));
    x_[128] = 0.0;
    for (int i = 0; i <= 128; ++i) {
      f_[i] = f(x_[i]);
      w_[i] = x_[i] * 0x1.0p-24;
    }
  }

  double operator()(std::uint32_t bits, std::mt19937_64& rng) const {
    for (;;) {
      const int i = static_cast<int>(bits & 0x7Fu);
      const double z = static_cast<double>(bits >> 8) * w_[i];  // uniform in [0, x_i)
      const double sign = (bits & 0x80u) ? -1.0 : 1.0;
      if (z < x_[i + 1]) return sign * z;  // inside the layer's core rectangle
      if (i == 0) return sign * tail(rng);
      // Wedge of layer i between x_[i+1] and x_[i]: accept under the density.
      const double y = f_[i] + uniform(rng) * (f_[i + 1] - f_[i]);
      if (y < std::exp(-0.5 * z * z)) return sign * z;
      bits = static_cast<std::uint32_t>(rng() >> 32);
    }
  }

 private:
  static constexpr double kR = 3.442619855899;
  static constexpr double kV = 9.91256303526217e-3;

  static double uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
  // (0, 1]: safe under log.
  static double uniform_open0(std::mt19937_64& rng) { return (static_cast<double>(rng() >> 11) + 1.0) * 0x1.0p-53; }

  // Marsaglia's tail method for |z| > r.
  static double tail(std::mt19937_64& rng) {
    for (;;) {
      const double a = -std::log(uniform_open0(rng)) / kR;
      const double b = -std::log(uniform_open0(rng));
      if (2.0 * b > a * a) return kR + a;
    }
  }

  std::array<double, 129> x_{};
  std::array<double, 129> f_{};
  std::array<double, 129> w_{};
};

const Ziggurat& ziggurat() {
  static const Ziggurat z;
  return z;
}

[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument("IMU error model " + field + ": " + what);
}

void check_noise(const std::string& triad, const SensorNoiseModel& n) {
  const auto nonneg = [&](const char* name, double v) {
    if (!(v >= 0.0) || !std::isfinite(v)) bad(triad + "_noise." + name, "must be a finite value ≥ 0");
  };
  nonneg("bias_white_sigma", n.bias_white_sigma);
  nonneg("scale_factor_white_sigma", n.scale_factor_white_sigma);
  nonneg("misalignment_white_sigma_rad", n.misalignment_white_sigma_rad);
  nonneg("bias_instability_sigma", n.bias_instability_sigma);
  nonneg("bias_instability_tau_s", n.bias_instability_tau_s);
  nonneg("random_walk", n.random_walk);
  if (n.bias_instability_sigma > 0.0 && !(n.bias_instability_tau_s > 0.0))
    bad(triad + "_noise.bias_instability_tau_s", "must be > 0 when bias_instability_sigma > 0");
}

void check_constants(const std::string& triad, const Eigen::Vector3d& k, const Eigen::Vector3d& b,
                     const Eigen::Matrix3d& L, double density, const char* density_name) {
  if (!k.allFinite()) bad(triad + ".scale_factor_error", "must be finite");
  if (!((Eigen::Vector3d::Ones() + k).minCoeff() > 0.0)) bad(triad + ".scale_factor_error", "1 + k must be > 0 on every axis");
  if (!b.allFinite()) bad(triad + ".bias", "must be finite");
  if (!L.allFinite()) bad(triad + ".misalignment_rad", "must be finite");
  if (!(density >= 0.0) || !std::isfinite(density)) bad(triad + "." + density_name, "must be a finite value ≥ 0");
}

}  // namespace

Eigen::Matrix3d AccelErrorModel::transfer_matrix() const {
  Eigen::Matrix3d M = misalignment_rad;
  M.diagonal().setZero();
  const Eigen::Matrix3d K = (Eigen::Vector3d::Ones() + scale_factor_error).asDiagonal();
  return K * (Eigen::Matrix3d::Identity() + M);
}

void validate(const ImuErrorModel& m) {
  check_constants("gyro", m.gyro.scale_factor_error, m.gyro.bias_radps, m.gyro.misalignment_rad, m.gyro.arw_radpsqrts,
                  "arw_radpsqrts");
  check_constants("accel", m.accel.scale_factor_error, m.accel.bias_mps2, m.accel.misalignment_rad,
                  m.accel.vrw_mpspsqrts, "vrw_mpspsqrts");
  check_noise("gyro", m.gyro_noise);
  check_noise("accel", m.accel_noise);
}

ImuSample to_imu_sample(const ImuIncrement& inc) {
  ImuSample s;
  s.device_time_ns = inc.t;
  s.gyro_radps = inc.dtheta_rad / inc.dt_s;
  s.accel_mps2 = inc.dv_mps / inc.dt_s;
  s.temperature_c = std::numeric_limits<double>::quiet_NaN();
  return s;
}

ImuSynthesizer::ImuSynthesizer(ImuErrorModel model, std::uint64_t seed) : model_(std::move(model)), rng_(seed) {
  validate(model_);
  // K·(I + L) of GyroErrorModel::transfer_matrix, kept as its factors K and L.
  const auto setup = [](Triad& t, const Eigen::Vector3d& k, const Eigen::Matrix3d& L, const Eigen::Vector3d& bias,
                        double density, const SensorNoiseModel& noise) {
    t.K = Eigen::Vector3d::Ones() + k;
    t.L = L;
    t.L.diagonal().setZero();
    t.bias = bias;
    t.white_density = density;
    t.noise = noise;
  };
  setup(gyro_, model_.gyro.scale_factor_error, model_.gyro.misalignment_rad,
        model_.gyro.bias_radps, model_.gyro.arw_radpsqrts, model_.gyro_noise);
  setup(accel_, model_.accel.scale_factor_error, model_.accel.misalignment_rad,
        model_.accel.bias_mps2, model_.accel.vrw_mpspsqrts, model_.accel_noise);
  // Gauss–Markov states start stationary.
  for (Triad* t : {&gyro_, &accel_})
    if (t->noise.bias_instability_sigma > 0.0)
      for (int i = 0; i < 3; ++i) t->gm[i] = t->noise.bias_instability_sigma * normal();
}

double ImuSynthesizer::normal() {
  if (next_normal_ == normals_.size()) {
    // Refill in one tight loop: the same stream as drawing one at a time, faster.
    const Ziggurat& z = ziggurat();
    for (std::size_t k = 0; k < normals_.size(); k += 2) {
      const std::uint64_t r = rng_();
      normals_[k] = z(static_cast<std::uint32_t>(r), rng_);
      normals_[k + 1] = z(static_cast<std::uint32_t>(r >> 32), rng_);
    }
    next_normal_ = 0;
  }
  return normals_[next_normal_++];
}

Eigen::Vector3d ImuSynthesizer::apply(Triad& tr, const Eigen::Vector3d& dx, double dt) {
  const SensorNoiseModel& n = tr.noise;
  // Drifting bias: update once per sample.
  if (n.bias_instability_sigma > 0.0) {
    // Recomputed when the interval changes by more than rounding of the time grid.
    if (!(std::abs(dt - tr.gm_dt) <= 1e-9 * dt)) {
      tr.gm_dt = dt;
      tr.gm_phi = std::exp(-dt / n.bias_instability_tau_s);
      tr.gm_drive = n.bias_instability_sigma * std::sqrt(-std::expm1(-2.0 * dt / n.bias_instability_tau_s));
    }
    for (int i = 0; i < 3; ++i) tr.gm[i] = tr.gm_phi * tr.gm[i] + tr.gm_drive * normal();
  }
  if (n.random_walk > 0.0) {
    const double s = n.random_walk * std::sqrt(dt);
    for (int i = 0; i < 3; ++i) tr.rw[i] += s * normal();
  }

  // Constant terms: (I + L)·Δx + (B + b_GM + b_RW)·Δt, before the scale factor.
  Eigen::Vector3d x = dx + tr.L * dx + (tr.bias + tr.gm + tr.rw) * dt;
  // Per-sample white noise of the misalignments and of the bias enters axis i only as
  // Σ_{j≠i} W_ij·Δx_j + w_B,i·Δt, a zero-mean normal of variance
  // σ_L²·Σ_{j≠i} Δx_j² + σ_B²·Δt²: drawn as one deviate per axis (same distribution).
  if (n.misalignment_white_sigma_rad > 0.0 || n.bias_white_sigma > 0.0) {
    const double sl2 = n.misalignment_white_sigma_rad * n.misalignment_white_sigma_rad;
    const double sb2dt2 = n.bias_white_sigma * n.bias_white_sigma * dt * dt;
    const Eigen::Vector3d sq = dx.cwiseProduct(dx);
    const double total = sq.sum();
    for (int i = 0; i < 3; ++i) x[i] += std::sqrt(sl2 * (total - sq[i]) + sb2dt2) * normal();
  }
  Eigen::Vector3d out;
  if (n.scale_factor_white_sigma > 0.0) {
    for (int i = 0; i < 3; ++i) out[i] = (tr.K[i] + n.scale_factor_white_sigma * normal()) * x[i];
  } else {
    out = tr.K.cwiseProduct(x);
  }
  if (tr.white_density > 0.0) {
    const double s = tr.white_density * std::sqrt(dt);
    for (int i = 0; i < 3; ++i) out[i] += s * normal();
  }
  return out;
}

ImuIncrement ImuSynthesizer::sample(GpsTimeNs t, double dt_s, const Eigen::Vector3d& dtheta_true,
                                    const Eigen::Vector3d& dv_true) {
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) throw std::invalid_argument("IMU sample interval must be > 0");
  ImuIncrement inc;
  inc.t = t;
  inc.dt_s = dt_s;
  inc.dtheta_rad = apply(gyro_, dtheta_true, dt_s);
  inc.dv_mps = apply(accel_, dv_true, dt_s);
  return inc;
}

ImuIncrement ImuSynthesizer::sample(const TruthEpoch& e) {
  if (!(e.interval_s > 0.0))
    throw std::invalid_argument("truth epoch ends no interval (epoch 0 of a trajectory): it has no IMU sample");
  return sample(e.t, e.interval_s, e.dtheta_ib_b_rad, e.dv_ib_b_mps);
}

void synthesize_imu(const Scenario& s, double rate_hz, const ImuErrorModel& model, std::uint64_t seed,
                    const std::function<void(const TruthEpoch&, const ImuIncrement*)>& sink) {
  ImuSynthesizer imu(model, seed);
  TruthGenerator g(s, rate_hz);
  TruthEpoch e;
  while (g.next(e)) {
    if (e.interval_s > 0.0) {
      const ImuIncrement inc = imu.sample(e);
      sink(e, &inc);
    } else {
      sink(e, nullptr);
    }
  }
}

std::vector<ImuIncrement> synthesize_imu(const Scenario& s, double rate_hz, const ImuErrorModel& model,
                                         std::uint64_t seed) {
  ImuSynthesizer imu(model, seed);
  TruthGenerator g(s, rate_hz);
  std::vector<ImuIncrement> out;
  out.reserve(g.epoch_count() > 0 ? g.epoch_count() - 1 : 0);
  TruthEpoch e;
  while (g.next(e))
    if (e.interval_s > 0.0) out.push_back(imu.sample(e));
  return out;
}

}  // namespace navcal::core
