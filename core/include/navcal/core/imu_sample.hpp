#pragma once
// One IMU sample as recorded: SI units, body frame, with its three time tags.
#include <Eigen/Core>
#include <cstdint>

#include "navcal/core/time.hpp"

namespace navcal::core {

struct ImuSample {
  GpsTimeNs device_time_ns = 0;      ///< the terminal's own time tag (GPS epoch)
  std::int64_t host_steady_ns = 0;   ///< host monotonic clock at reception
  std::int64_t host_system_ns = 0;   ///< host system (UTC) clock at reception, ns since 1970
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();   ///< ω_ib_b as output [rad/s]
  Eigen::Vector3d accel_mps2 = Eigen::Vector3d::Zero();   ///< f_ib_b as output [m/s²]
  double temperature_c = 0.0;        ///< sensor temperature [°C] (NaN when absent)
};

}  // namespace navcal::core
