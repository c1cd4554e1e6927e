#pragma once
// The virtual station's clock: GPS time that runs at N× real time.
#include <chrono>
#include <stdexcept>

#include "navcal/core/time.hpp"

namespace navcal::drivers::emulators {

class VirtualClock {
 public:
  /// `speed` ≥ 1e-3 (1 = real time); starts at `start` GPS time now.
  VirtualClock(double speed, core::GpsTimeNs start)
      : speed_(speed), start_(start), origin_(std::chrono::steady_clock::now()) {
    if (!(speed >= 1e-3 && speed <= 1e5)) throw std::invalid_argument("virtual clock speed must be within 0.001…100000");
  }
  double speed() const { return speed_; }
  core::GpsTimeNs start() const { return start_; }
  core::GpsTimeNs now() const {
    auto real = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - origin_).count();
    return start_ + static_cast<core::GpsTimeNs>(real * speed_);
  }

 private:
  double speed_;
  core::GpsTimeNs start_;
  std::chrono::steady_clock::time_point origin_;
};

}  // namespace navcal::drivers::emulators
