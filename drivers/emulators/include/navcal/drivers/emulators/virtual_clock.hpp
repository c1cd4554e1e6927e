#pragma once
// The virtual station's clock: GPS time that runs at N× real time. The speed
// may change while devices read the clock (a station idles at real time and
// runs at its virtual speed while a job acquires): time goes on from where it
// was, never backwards.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <stdexcept>

#include "navcal/core/time.hpp"

namespace navcal::drivers::emulators {

class VirtualClock {
 public:
  /// `speed` ≥ 1e-3 (1 = real time); starts at `start` GPS time now.
  VirtualClock(double speed, core::GpsTimeNs start)
      : speed_(check(speed)), start_(start), origin_ns_(steady_ns()), first_start_(start) {}
  double speed() const {
    double s = 0;
    read([&] { s = speed_.load(std::memory_order_relaxed); });
    return s;
  }
  /// The time the clock started at.
  core::GpsTimeNs start() const { return first_start_; }
  core::GpsTimeNs now() const {
    core::GpsTimeNs t = 0;
    // The steady clock is read inside the sequence: a reading that a change of
    // speed overlapped is taken again, so no reading passes the time the change
    // went on from.
    read([&] {
      t = at(steady_ns(), speed_.load(std::memory_order_relaxed), start_.load(std::memory_order_relaxed),
             origin_ns_.load(std::memory_order_relaxed));
    });
    return t;
  }
  /// From now on the clock runs at `speed` (within 0.001…100000), going on
  /// from the time it shows now.
  void set_speed(double speed) {
    check(speed);
    const std::lock_guard<std::mutex> writer(write_mu_);
    seq_.fetch_add(1, std::memory_order_seq_cst);  // odd: a change is under way
    const std::int64_t origin = steady_ns();
    const core::GpsTimeNs t = at(origin, speed_.load(std::memory_order_relaxed), start_.load(std::memory_order_relaxed),
                                 origin_ns_.load(std::memory_order_relaxed));
    start_.store(t, std::memory_order_relaxed);
    origin_ns_.store(origin, std::memory_order_relaxed);
    speed_.store(speed, std::memory_order_relaxed);
    seq_.fetch_add(1, std::memory_order_seq_cst);
  }

 private:
  static double check(double speed) {
    if (!(speed >= 1e-3 && speed <= 1e5)) throw std::invalid_argument("virtual clock speed must be within 0.001…100000");
    return speed;
  }
  static core::GpsTimeNs at(std::int64_t steady, double speed, core::GpsTimeNs start, std::int64_t origin) {
    return start + static_cast<core::GpsTimeNs>(static_cast<double>(steady - origin) * speed);
  }
  static std::int64_t steady_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }
  /// A consistent read of the fields (a sequence lock: readers never wait on a
  /// mutex; a reader that overlapped a change reads again).
  template <class F>
  void read(F f) const {
    for (;;) {
      const std::uint32_t before = seq_.load(std::memory_order_seq_cst);
      if (before & 1u) continue;
      f();
      std::atomic_thread_fence(std::memory_order_acquire);  // the reads above stay above the check
      if (seq_.load(std::memory_order_seq_cst) == before) return;
    }
  }

  std::atomic<std::uint32_t> seq_{0};
  std::atomic<double> speed_;
  std::atomic<core::GpsTimeNs> start_;
  std::atomic<std::int64_t> origin_ns_;
  core::GpsTimeNs first_start_;
  std::mutex write_mu_;  ///< one change at a time
};

}  // namespace navcal::drivers::emulators
