#pragma once
// What the physical world tells a sensor sitting on the table's inner plate.
#include <Eigen/Core>
#include <functional>

#include "navcal/core/time.hpp"

namespace navcal::drivers::emulators {

/// Kinematics of the inner plate at one physics step.
struct PlateMotion {
  core::GpsTimeNs t = 0;
  double dt_s = 0;                       ///< length of the step that ended at t
  Eigen::Matrix3d C_plate_n = Eigen::Matrix3d::Identity();  ///< plate → ENU at t
  /// Mean angular rate of the plate relative to the earth over the step,
  /// in plate axes [rad/s] (the table's own motion, no earth rate).
  Eigen::Vector3d omega_np_p_radps = Eigen::Vector3d::Zero();
};

/// Called from the physics thread after every step, in time order.
using PlateMotionHandler = std::function<void(const PlateMotion&)>;

}  // namespace navcal::drivers::emulators
