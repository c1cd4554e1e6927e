#pragma once
// IMU sensor error model and synthesis (SPEC §6.3.2 Table 1, §7.2.2–7.2.4).
//
// Gyro output model, per axis triad:
//     F = K·[(I + L)·ω + B] + n
// with K = diag(1 + k_x, 1 + k_y, 1 + k_z) (k = scale-factor error, ratio),
// L the misalignment matrix with zero diagonal where L_ij couples rotation
// about body axis j into gyro i (rotation about X gives L_yx and L_zx),
// B the bias as an input-equivalent rate [rad/s] (so that the four-position
// estimate B = ΣF̄/(4K) of SPEC §7.2.3 recovers it exactly),
// and n white noise with angle random walk N [rad/√s]: per sample of interval
// Δt the noise standard deviation is N/√Δt.
#include <Eigen/Core>
#include <cstdint>
#include <random>

namespace navcal::core {

struct GyroErrorModel {
  Eigen::Vector3d scale_factor_error = Eigen::Vector3d::Zero();  ///< k_i, ratio (ppm·1e−6)
  Eigen::Vector3d bias_radps = Eigen::Vector3d::Zero();           ///< B_i [rad/s]
  Eigen::Matrix3d misalignment_rad = Eigen::Matrix3d::Zero();     ///< L_ij [rad], diagonal ignored
  double arw_radpsqrts = 0.0;  ///< angle random walk N [rad/√s]

  /// K·(I + L) with the diagonal of L forced to zero.
  Eigen::Matrix3d transfer_matrix() const;
};

/// Seeded synthesis of gyro output from true body rates.
/// Deterministic for a given seed and call sequence.
class GyroSynthesizer {
 public:
  GyroSynthesizer(GyroErrorModel model, std::uint64_t seed);

  /// Output [rad/s] for a sample whose true mean body rate over the sample
  /// interval is `omega_ib_b_radps`; `dt_s` (> 0) sets the white-noise level.
  Eigen::Vector3d sample(const Eigen::Vector3d& omega_ib_b_radps, double dt_s);

  const GyroErrorModel& model() const { return model_; }

 private:
  GyroErrorModel model_;
  Eigen::Matrix3d transfer_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace navcal::core
