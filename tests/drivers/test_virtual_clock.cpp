// The virtual station's clock: its rate, and its speed changed while devices read it.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "navcal/drivers/emulators/virtual_clock.hpp"

namespace {

using navcal::drivers::emulators::VirtualClock;
using namespace std::chrono_literals;

/// Virtual seconds per real second over `real`, measured on the steady clock.
double measured_speed(const VirtualClock& c, std::chrono::milliseconds real) {
  const auto w0 = std::chrono::steady_clock::now();
  const auto t0 = c.now();
  std::this_thread::sleep_for(real);
  const auto t1 = c.now();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  return static_cast<double>(t1 - t0) * 1e-9 / wall;
}

TEST(VirtualClock, RunsAtItsSpeedAndAtANewOneFromWhereItWas) {
  VirtualClock c(100.0, 1'000'000'000'000);
  EXPECT_EQ(c.start(), 1'000'000'000'000);
  EXPECT_GE(c.now(), c.start());
  EXPECT_NEAR(measured_speed(c, 200ms), 100.0, 10.0);
  const auto before = c.now();
  c.set_speed(1.0);
  const auto after = c.now();
  EXPECT_GE(after, before) << "a slower clock goes on from where it was";
  EXPECT_LT(after - before, 50'000'000) << "and does not jump";
  EXPECT_EQ(c.speed(), 1.0);
  EXPECT_NEAR(measured_speed(c, 200ms), 1.0, 0.2);
  c.set_speed(400.0);
  EXPECT_NEAR(measured_speed(c, 200ms), 400.0, 40.0);
  EXPECT_EQ(c.start(), 1'000'000'000'000) << "start() stays the time it started at";
  EXPECT_THROW(c.set_speed(0.0), std::invalid_argument);
  EXPECT_THROW(c.set_speed(1e6), std::invalid_argument);
  EXPECT_EQ(c.speed(), 400.0) << "a refused speed changes nothing";
}

TEST(VirtualClock, ReadersNeverSeeTimeGoBackWhileTheSpeedChanges) {
  VirtualClock c(400.0, 0);
  std::atomic<bool> stop{false};
  std::atomic<long> reads{0}, backwards{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r)
    readers.emplace_back([&] {
      auto last = c.now();
      while (!stop.load(std::memory_order_relaxed)) {
        const auto t = c.now();
        if (t < last) backwards.fetch_add(1);
        last = t;
        reads.fetch_add(1, std::memory_order_relaxed);
      }
    });
  // At least 2000 changes, and on until the readers have read across them
  // (on a loaded machine the readers may barely have started by then).
  const auto limit = std::chrono::steady_clock::now() + 20s;
  for (int i = 0; i < 2000 || (reads.load() < 20000 && std::chrono::steady_clock::now() < limit); ++i)
    c.set_speed(i % 2 == 0 ? 1.0 : 400.0);
  stop = true;
  for (auto& t : readers) t.join();
  EXPECT_EQ(backwards.load(), 0) << "of " << reads.load() << " reads";
  EXPECT_GT(reads.load(), 1000);
}

}  // namespace
