// Gyro error model and seeded synthesis (imu_error_model.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "navcal/core/imu_error_model.hpp"

namespace navcal::core {
namespace {

GyroErrorModel example_model() {
  GyroErrorModel m;
  m.scale_factor_error = {100e-6, -200e-6, 50e-6};
  m.bias_radps = {1e-5, -2e-5, 3e-5};
  m.misalignment_rad << 7.0, 1e-4, -2e-4,  // diagonal entries must be ignored
      3e-4, 9.0, 4e-4,                      //
      -5e-4, 6e-4, -3.0;
  return m;
}

// Guards: transfer = K(I+L) with L's diagonal forced to zero, entry by entry:
// T_ij = (1 + k_i)(δ_ij + L_ij).
TEST(GyroErrorModel, TransferMatrixKnownKandL) {
  const GyroErrorModel m = example_model();
  const Eigen::Matrix3d T = m.transfer_matrix();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const double L = i == j ? 0.0 : m.misalignment_rad(i, j);
      EXPECT_DOUBLE_EQ(T(i, j), (1.0 + m.scale_factor_error[i]) * ((i == j ? 1.0 : 0.0) + L)) << i << "," << j;
    }
  }
  // Rotation about X couples into gyros Y and Z through L_yx and L_zx.
  const Eigen::Vector3d out = T * Eigen::Vector3d(1, 0, 0);
  EXPECT_DOUBLE_EQ(out.y(), (1.0 - 200e-6) * 3e-4);
  EXPECT_DOUBLE_EQ(out.z(), (1.0 + 50e-6) * -5e-4);
}

// Guards: with zero noise the output is exactly F = K[(I+L)ω + B], written out
// component by component independently of transfer_matrix().
TEST(GyroSynthesizer, ZeroNoiseReproducesModel) {
  const GyroErrorModel m = example_model();
  GyroSynthesizer syn(m, 42);
  const Eigen::Vector3d omega(0.3, -1.2, 2.5);
  const Eigen::Vector3d F = syn.sample(omega, 0.01);
  for (int i = 0; i < 3; ++i) {
    double coupled = omega[i];
    for (int j = 0; j < 3; ++j)
      if (j != i) coupled += m.misalignment_rad(i, j) * omega[j];
    const double expected = (1.0 + m.scale_factor_error[i]) * (coupled + m.bias_radps[i]);
    EXPECT_NEAR(F[i], expected, 1e-15) << "axis " << i;
  }
  // The four-position estimate B = ΣF̄/(4K) at zero rate recovers B (header's bias convention).
  const Eigen::Vector3d F0 = syn.sample(Eigen::Vector3d::Zero(), 0.01);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(F0[i] / (1.0 + m.scale_factor_error[i]), m.bias_radps[i], 1e-18);
}

// Guards: the white-noise level per sample is N/√Δt (fixed seed, 40000 samples per
// axis: the relative standard error of a sample std is 1/√(2n) = 0.35 %, so 2 % is ~6σ).
TEST(GyroSynthesizer, NoiseStdMatchesArw) {
  GyroErrorModel m;
  m.arw_radpsqrts = 2e-4;
  const double dt = 0.005;
  const double sigma = m.arw_radpsqrts / std::sqrt(dt);
  GyroSynthesizer syn(m, 20240601);
  const int n = 40000;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d s = syn.sample(Eigen::Vector3d::Zero(), dt);
    sum += s;
    sum_sq += s.cwiseProduct(s);
  }
  for (int i = 0; i < 3; ++i) {
    const double mean = sum[i] / n;
    const double var = (sum_sq[i] - n * mean * mean) / (n - 1);
    EXPECT_NEAR(std::sqrt(var), sigma, 0.02 * sigma) << "axis " << i;
    EXPECT_NEAR(mean, 0.0, 5.0 * sigma / std::sqrt(n)) << "axis " << i;
  }
  // Halving Δt raises the per-sample noise by √2.
  GyroSynthesizer syn2(m, 7);
  double ss = 0.0;
  for (int k = 0; k < n; ++k) {
    const double v = syn2.sample(Eigen::Vector3d::Zero(), dt / 2).x();
    ss += v * v;
  }
  EXPECT_NEAR(std::sqrt(ss / n), sigma * std::sqrt(2.0), 0.02 * sigma * std::sqrt(2.0));
}

// Guards: determinism — same seed and calls → identical output; another seed differs.
TEST(GyroSynthesizer, SameSeedSameSequence) {
  GyroErrorModel m = example_model();
  m.arw_radpsqrts = 1e-3;
  GyroSynthesizer a(m, 123), b(m, 123), c(m, 124);
  bool any_difference = false;
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector3d w(0.1 * k, -0.05 * k, 0.2);
    const Eigen::Vector3d sa = a.sample(w, 0.01);
    const Eigen::Vector3d sb = b.sample(w, 0.01);
    const Eigen::Vector3d sc = c.sample(w, 0.01);
    EXPECT_EQ(sa, sb) << "sample " << k;
    any_difference = any_difference || sa != sc;
  }
  EXPECT_TRUE(any_difference);
}

// Guards: invalid configuration and sample intervals are rejected.
TEST(GyroSynthesizer, RejectsBadInput) {
  GyroErrorModel m;
  m.arw_radpsqrts = -1e-4;
  EXPECT_THROW(GyroSynthesizer(m, 1), std::invalid_argument);
  m.arw_radpsqrts = std::nan("");
  EXPECT_THROW(GyroSynthesizer(m, 1), std::invalid_argument);
  m.arw_radpsqrts = 0.0;
  m.bias_radps.x() = std::nan("");
  EXPECT_THROW(GyroSynthesizer(m, 1), std::invalid_argument);
  GyroSynthesizer ok(GyroErrorModel{}, 1);
  EXPECT_THROW(ok.sample(Eigen::Vector3d::Zero(), 0.0), std::invalid_argument);
  EXPECT_THROW(ok.sample(Eigen::Vector3d::Zero(), -0.01), std::invalid_argument);
  EXPECT_THROW(ok.sample(Eigen::Vector3d::Zero(), std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace navcal::core
