#include "navcal/drivers/emulators/virtual_station.hpp"

#include <algorithm>

#include <chrono>

namespace navcal::drivers::emulators {

core::GpsTimeNs gps_now_from_system_clock() {
  // GPS epoch 1980-01-06 is 315964800 s after the Unix epoch; GPST − UTC = 18 s since 2017-01-01.
  constexpr std::int64_t kGpsEpochUnix_s = 315'964'800;
  constexpr std::int64_t kLeapSeconds = 18;
  const auto unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::system_clock::now().time_since_epoch()).count();
  return unix_ns - kGpsEpochUnix_s * core::kNsPerSecond + kLeapSeconds * core::kNsPerSecond;
}

VirtualStation::VirtualStation(VirtualStationConfig cfg) : cfg_(std::move(cfg)) {
  cfg_.terminal.latitude_rad = cfg_.latitude_rad;
  cfg_.terminal.height_m = cfg_.height_m;
  cfg_.terminal.longitude_rad = cfg_.longitude_rad;
  clock_ = std::make_shared<VirtualClock>(cfg_.speed, std::max(gps_now_from_system_clock(), cfg_.clock_not_before_ns));
  terminal_ = std::make_unique<VirtualTerminal>(cfg_.terminal);
  turntable_ = std::make_unique<TurntableEmulator>(cfg_.turntable, clock_);
  turntable_->on_motion([t = terminal_.get()](const PlateMotion& m) { t->on_plate_motion(m); });
  simulator_ = std::make_unique<GsimEmulator>(cfg_.simulator, clock_);
  simulator_->set_feed(terminal_->feed());
  environment_ = std::make_unique<EnvironmentEmulator>(cfg_.environment);
  fixture_ = std::make_unique<VirtualFixture>(*terminal_);
}

VirtualStation::~VirtualStation() { stop(); }

void VirtualStation::start() {
  if (started_) return;
  terminal_->start();
  try {
    turntable_->start();
    try {
      simulator_->start();
      try {
        environment_->start();
      } catch (...) {
        simulator_->stop();
        throw;
      }
    } catch (...) {
      turntable_->stop();
      throw;
    }
  } catch (...) {
    terminal_->stop();
    throw;
  }
  started_ = true;
}

void VirtualStation::stop() noexcept {
  if (!started_) return;
  // The producers first: no more motion or simulator feed reaches the terminal.
  environment_->stop();
  simulator_->stop();
  turntable_->stop();
  terminal_->stop();
  started_ = false;
}

}  // namespace navcal::drivers::emulators
