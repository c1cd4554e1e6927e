#include "navcal/drivers/emulators/resting_plate.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>

namespace navcal::drivers::emulators {

struct RestingPlate::Impl {
  RestingPlateConfig cfg;
  std::shared_ptr<const VirtualClock> clock;
  PlateMotionHandler handler;
  Eigen::Matrix3d C_plate_n;
  std::atomic<bool> running{false};
  std::thread thread;

  void run() {
    const auto step_ns = static_cast<core::GpsTimeNs>(std::llround(cfg.step_s * 1e9));
    core::GpsTimeNs t = clock->now();
    PlateMotion m;
    m.dt_s = static_cast<double>(step_ns) * 1e-9;
    m.C_plate_n = C_plate_n;
    m.omega_np_p_radps.setZero();
    while (running.load()) {
      // Every step up to the clock's present, then wait for the next one (at most
      // 1 ms of real time, so that stop() is prompt at any speed).
      const core::GpsTimeNs now = clock->now();
      while (t + step_ns <= now && running.load()) {
        t += step_ns;
        m.t = t;
        handler(m);
      }
      const double wait_s = static_cast<double>(t + step_ns - clock->now()) * 1e-9 / clock->speed();
      std::this_thread::sleep_for(std::chrono::duration<double>(std::clamp(wait_s, 1e-4, 1e-3)));
    }
  }
};

RestingPlate::RestingPlate(RestingPlateConfig cfg, std::shared_ptr<const VirtualClock> clock, PlateMotionHandler handler)
    : impl_(std::make_unique<Impl>()) {
  if (!(cfg.step_s > 0.0 && cfg.step_s <= 1.0)) throw std::invalid_argument("resting plate: step_s must be within (0, 1] s");
  if (!std::isfinite(cfg.heading_rad)) throw std::invalid_argument("resting plate: heading_rad must be finite");
  if (!clock || !handler) throw std::invalid_argument("resting plate: needs a clock and a motion handler");
  impl_->cfg = cfg;
  impl_->clock = std::move(clock);
  impl_->handler = std::move(handler);
  // Level, plate x at the heading: x = (sin ψ, cos ψ, 0), y = z × x, z up.
  const double s = std::sin(cfg.heading_rad), c = std::cos(cfg.heading_rad);
  impl_->C_plate_n << s, -c, 0.0,  //
      c, s, 0.0,                   //
      0.0, 0.0, 1.0;
}

RestingPlate::~RestingPlate() { stop(); }

void RestingPlate::start() {
  if (impl_->running.exchange(true)) return;
  impl_->thread = std::thread([this] { impl_->run(); });
}

void RestingPlate::stop() noexcept {
  if (!impl_->running.exchange(false)) return;
  if (impl_->thread.joinable()) impl_->thread.join();
}

const Eigen::Matrix3d& RestingPlate::C_plate_n() const { return impl_->C_plate_n; }

}  // namespace navcal::drivers::emulators
