#pragma once
// A plate at rest on the bench, for a virtual terminal that runs on its own
// (`navcal emulate terminal`): a thread that hands the terminal the plate's
// (zero) motion in fixed steps of virtual time, paced by a VirtualClock, as the
// turntable emulator's physics thread does for a terminal on the table.
#include <Eigen/Core>
#include <memory>

#include "navcal/drivers/emulators/plate_motion.hpp"
#include "navcal/drivers/emulators/virtual_clock.hpp"

namespace navcal::drivers::emulators {

struct RestingPlateConfig {
  double step_s = 1e-3;  ///< virtual time per motion step, > 0
  /// Azimuth of the plate's x axis, clockwise from north [rad]; the plate is level
  /// (its z axis up). 90° (the default) puts plate x east and y north.
  double heading_rad = 1.5707963267948966;
};

class RestingPlate {
 public:
  /// Throws std::invalid_argument for a step that is not > 0 and finite.
  RestingPlate(RestingPlateConfig cfg, std::shared_ptr<const VirtualClock> clock, PlateMotionHandler handler);
  ~RestingPlate();
  RestingPlate(const RestingPlate&) = delete;
  RestingPlate& operator=(const RestingPlate&) = delete;
  void start();
  void stop() noexcept;
  /// plate → ENU.
  const Eigen::Matrix3d& C_plate_n() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers::emulators
