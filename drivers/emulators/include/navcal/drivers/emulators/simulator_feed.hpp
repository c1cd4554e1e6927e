#pragma once
// What the GNSS/INS joint simulator hands the terminal under test, inside the
// virtual station: the simulated IMU's output (on real hardware a cable into the
// terminal's external-IMU input, §7.2.5.1 c) and the GNSS fixes the terminal's
// receiver would make from the simulated RF (DGNSS- or RTK-grade; nothing
// while the signal is off). Handlers are called from the simulator's thread,
// in time order, IMU increments and fixes interleaved by time tag.
#include <cstddef>
#include <functional>

#include "navcal/core/gnss_ins_filter.hpp"
#include "navcal/core/imu_synthesis.hpp"

namespace navcal::drivers::emulators {

/// One receiver fix as the terminal's GNSS engine would produce it.
struct GnssObservation {
  core::GnssFix fix;     ///< antenna position (and velocity), 1σ, solution type
  int satellites = 0;    ///< satellites used
  double pdop = 0.0;
};

struct SimulatorFeed {
  /// The simulated IMU's increment over each output interval (error model applied).
  std::function<void(const core::ImuIncrement&)> imu;
  /// Each GNSS fix, at its time tag.
  std::function<void(const GnssObservation&)> gnss;
  /// What the terminal still has to send its clients [bytes]: the simulator
  /// waits while it is large, so that a slow reader of the terminal's output
  /// is not outrun (and dropped) at a high virtual speed. Any thread.
  std::function<std::size_t()> backlog_bytes;
};

}  // namespace navcal::drivers::emulators
