#pragma once
// Kinematics of the three-axis gimbal chain of the virtual table (private to
// drivers). C_plate_n = Rz(outer)·Rx(middle)·Rz(inner): right-handed rotations
// about ENU "up" (outer, and inner when middle = 0) and "east" (middle).
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace navcal::drivers::turntable_kinematics {

/// Plate → ENU for gimbal angles [rad] (inner, middle, outer).
inline Eigen::Matrix3d plate_to_enu(double inner_rad, double middle_rad, double outer_rad) {
  const Eigen::Matrix3d Ro = Eigen::AngleAxisd(outer_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3d Rm = Eigen::AngleAxisd(middle_rad, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Ri = Eigen::AngleAxisd(inner_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return Ro * Rm * Ri;
}

/// Mean angular velocity [rad/s] of the plate relative to ENU over a step of
/// `dt_s`, in plate axes, from the attitudes at the start and the end of the
/// step. The rotation vector of ΔC = C_startᵀ·C_end is the same in the start
/// and end plate axes (it is ΔC's own axis), and for a constant body rate ω it
/// is exactly ω·dt, so the mean is exact for constant rates. Requires the
/// rotation over one step to stay below π.
inline Eigen::Vector3d mean_body_rate(const Eigen::Matrix3d& C_start, const Eigen::Matrix3d& C_end, double dt_s) {
  const Eigen::Quaterniond dq(C_start.transpose() * C_end);
  const Eigen::AngleAxisd aa(dq.normalized());  // angle from atan2: accurate for small angles
  return aa.axis() * (aa.angle() / dt_s);
}

}  // namespace navcal::drivers::turntable_kinematics
