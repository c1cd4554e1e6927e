#include "navcal/core/imu_error_model.hpp"

#include <cmath>
#include <stdexcept>

namespace navcal::core {

Eigen::Matrix3d GyroErrorModel::transfer_matrix() const {
  Eigen::Matrix3d L = misalignment_rad;
  L.diagonal().setZero();
  const Eigen::Matrix3d K = (Eigen::Vector3d::Ones() + scale_factor_error).asDiagonal();
  return K * (Eigen::Matrix3d::Identity() + L);
}

GyroSynthesizer::GyroSynthesizer(GyroErrorModel model, std::uint64_t seed)
    : model_(std::move(model)), transfer_(model_.transfer_matrix()), rng_(seed) {
  if (!(model_.arw_radpsqrts >= 0.0)) throw std::invalid_argument("angle random walk must be ≥ 0");
  if (!transfer_.allFinite() || !model_.bias_radps.allFinite()) throw std::invalid_argument("gyro error model has non-finite terms");
}

Eigen::Vector3d GyroSynthesizer::sample(const Eigen::Vector3d& omega_ib_b_radps, double dt_s) {
  if (!(dt_s > 0.0)) throw std::invalid_argument("sample interval must be > 0");
  const Eigen::Vector3d K = Eigen::Vector3d::Ones() + model_.scale_factor_error;
  Eigen::Vector3d out = transfer_ * omega_ib_b_radps + K.cwiseProduct(model_.bias_radps);
  if (model_.arw_radpsqrts > 0.0) {
    const double sigma = model_.arw_radpsqrts / std::sqrt(dt_s);
    for (int i = 0; i < 3; ++i) out[i] += sigma * normal_(rng_);
  }
  return out;
}

}  // namespace navcal::core
