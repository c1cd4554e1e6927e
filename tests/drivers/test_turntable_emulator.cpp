// The CALTT-3 emulator seen from an outside tool: a bare libmodbus client
// (RawClient) on the register map, no driver logic in between.
#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/caltt3.hpp"
#include "navcal/drivers/emulators/plate_motion.hpp"
#include "navcal/drivers/emulators/turntable_emulator.hpp"
#include "navcal/drivers/turntable.hpp"
#include "test_turntable_support.hpp"

namespace {

using namespace std::chrono_literals;
using navcal::drivers::AxisMode;
using navcal::drivers::TableState;
using navcal::drivers::emulators::PlateMotion;
using navcal::drivers::emulators::TableFault;
using navcal::drivers::emulators::TurntableEmulator;
using navcal::drivers::emulators::TurntableEmulatorConfig;
using navcal::test::RawClient;
using navcal::test::wait_for;
namespace c3 = navcal::drivers::caltt3;
namespace core = navcal::core;

constexpr int kInner = 1, kMiddle = 2, kOuter = 3;
constexpr double kStep_s = 1e-3;  // the emulator's default physics step

/// One axis' input-register block (B+0 … B+15), decoded.
struct AxisRegs {
  std::uint16_t mode = 0, status = 0, fault = 0;
  double pos_f32_deg = 0, rate_dps = 0, accel_dps2 = 0, pos_error_deg = 0;
  std::int32_t udeg = 0, turns = 0;
  double position_deg() const { return turns * 360.0 + udeg * 1e-6; }  // full resolution
  bool has(std::uint16_t bit) const { return (status & bit) != 0; }
};

/// The global input-register block (0 … 9), decoded.
struct GlobalRegs {
  std::uint16_t map_version = 0, state = 0, status = 0, fault = 0, ack_seq = 0, result = 0, num_axes = 0;
  std::uint32_t cycles = 0;
  bool has(std::uint16_t bit) const { return (status & bit) != 0; }
};

AxisRegs read_axis(RawClient& c, int n) {
  std::uint16_t r[16];
  if (modbus_read_input_registers(c.ctx(), c3::axis_base(n), 16, r) != 16)
    throw std::runtime_error(std::string("read axis block failed: ") + modbus_strerror(errno));
  const auto o = c3::WordOrder::ABCD;
  AxisRegs a;
  a.mode = r[c3::IR_MODE_ACT];
  a.status = r[c3::IR_AXIS_STATUS];
  a.fault = r[c3::IR_FAULT_CODE];
  a.pos_f32_deg = c3::decode_f32(&r[c3::IR_ACT_POSITION], o);
  a.rate_dps = c3::decode_f32(&r[c3::IR_ACT_RATE], o);
  a.accel_dps2 = c3::decode_f32(&r[c3::IR_ACT_ACCEL], o);
  a.pos_error_deg = c3::decode_f32(&r[c3::IR_POSITION_ERROR], o);
  a.udeg = c3::decode_i32(&r[c3::IR_POSITION_UDEG], o);
  a.turns = c3::decode_i32(&r[c3::IR_POSITION_TURNS], o);
  return a;
}

GlobalRegs read_global(RawClient& c) {
  std::uint16_t r[10];
  if (modbus_read_input_registers(c.ctx(), 0, 10, r) != 10)
    throw std::runtime_error(std::string("read global block failed: ") + modbus_strerror(errno));
  GlobalRegs g;
  g.map_version = r[c3::IR_MAP_VERSION];
  g.state = r[c3::IR_DEVICE_STATE];
  g.status = r[c3::IR_GLOBAL_STATUS];
  g.fault = r[c3::IR_GLOBAL_FAULT];
  g.ack_seq = r[c3::IR_CMD_ACK_SEQ];
  g.result = r[c3::IR_CMD_RESULT];
  g.cycles = c3::decode_u32(&r[c3::IR_CYCLE_COUNT], c3::WordOrder::ABCD);
  g.num_axes = r[c3::IR_NUM_AXES];
  return g;
}

std::uint16_t state_of(TableState s) { return static_cast<std::uint16_t>(s); }

/// Position mode on axis n to `pos_deg` at up to `speed_dps`.
std::uint16_t go_position(RawClient& c, int n, float pos_deg, float speed_dps) {
  c.write_f32(c3::axis_base(n) + c3::HR_POS_SETPOINT, pos_deg);
  c.write_f32(c3::axis_base(n) + c3::HR_RATE_SETPOINT, speed_dps);
  c.write(c3::axis_base(n) + c3::HR_MODE_REQ, static_cast<std::uint16_t>(AxisMode::Position));
  return c.axis(n, c3::Go);
}

Eigen::Matrix3d rz(double a) {
  Eigen::Matrix3d m;
  m << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return m;
}
Eigen::Matrix3d rx(double a) {
  Eigen::Matrix3d m;
  m << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return m;
}

class TurntableEmulatorRaw : public ::testing::Test {
 protected:
  void start(TurntableEmulatorConfig cfg = {}, navcal::drivers::emulators::PlateMotionHandler h = {}) {
    emu = std::make_unique<TurntableEmulator>(cfg, clock);
    if (h) emu->on_motion(std::move(h));
    emu->start();
    ASSERT_GT(emu->port(), 0);
    raw = std::make_unique<RawClient>(emu->port());
  }
  /// The watchdog is tested on its own; elsewhere the raw client sends no heartbeat.
  void long_watchdog() { raw->write(c3::HR_WATCHDOG_MS, 60000); }

  /// Sample axis n until `pred(regs)` holds (wall timeout).
  template <class P>
  AxisRegs wait_axis(int n, P pred, std::chrono::milliseconds timeout = 5000ms) {
    AxisRegs last;
    const bool ok = wait_for([&] {
      last = read_axis(*raw, n);
      return pred(last);
    }, timeout);
    EXPECT_TRUE(ok) << "axis " << n << " did not reach the expected state: status 0x" << std::hex << last.status << std::dec
                    << ", rate " << last.rate_dps << " °/s, position " << last.position_deg() << "°";
    return last;
  }

  std::shared_ptr<navcal::drivers::emulators::VirtualClock> clock = navcal::test::fast_clock(20.0);
  std::unique_ptr<TurntableEmulator> emu;
  std::unique_ptr<RawClient> raw;
};

TEST_F(TurntableEmulatorRaw, ReportsMapIdentityAndIdleState) {
  ASSERT_NO_FATAL_FAILURE(start());
  const GlobalRegs g = read_global(*raw);
  EXPECT_EQ(g.map_version, c3::kMapVersion);
  EXPECT_EQ(g.num_axes, 3);
  EXPECT_EQ(g.state, state_of(TableState::Idle));
  EXPECT_FALSE(g.has(c3::InterlockClosed));
  EXPECT_EQ(raw->hr(c3::HR_WATCHDOG_MS), 1000);
  // The physics runs: the cycle counter advances.
  EXPECT_TRUE(wait_for([&] { return read_global(*raw).cycles > g.cycles + 100; }, 3000ms));
  // A command on a disabled axis with the interlock open is refused as not ready.
  EXPECT_EQ(raw->go_rate(kInner, 10.0f), c3::NotReady);
  EXPECT_EQ(raw->ir(c3::IR_CMD_RESULT), c3::NotReady);
  // A CMD_SEQ bump without any command register set is a bad command.
  EXPECT_EQ(raw->commit(), c3::BadCommand);
}

TEST_F(TurntableEmulatorRaw, RateModeReachesSetRateWithinAccelerationLimit) {
  ASSERT_NO_FATAL_FAILURE(start());
  long_watchdog();
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kInner));
  EXPECT_EQ(read_global(*raw).state, state_of(TableState::Ready));

  // Phase 1: 0 → 50 °/s at 100 °/s² takes at least 0.5 s of simulated time (500 steps).
  // Phase 2: 50 → 250 °/s asking for far more than the axis' 1000 °/s²: clamped, ≥ 0.2 s.
  struct Phase { float rate_dps, accel_req_dps2; double accel_eff_dps2; };
  double from_dps = 0;
  for (const Phase ph : {Phase{50.0f, 100.0f, 100.0}, Phase{250.0f, 1e6f, 1000.0}}) {
    raw->write_f32(c3::axis_base(kInner) + c3::HR_ACCEL_LIMIT, ph.accel_req_dps2);
    const std::uint32_t c0 = read_global(*raw).cycles;  // the command comes after this step
    ASSERT_EQ(raw->go_rate(kInner, ph.rate_dps), c3::Ok);
    bool reached = false;
    std::uint32_t steps_to_reach = 0;
    AxisRegs a;
    const bool settled = wait_for([&] {
      a = read_axis(*raw, kInner);
      const std::uint32_t after = read_global(*raw).cycles;
      // The snapshot was taken at most (after − c0) steps after the command.
      const double max_change = ph.accel_eff_dps2 * (after - c0) * kStep_s;
      EXPECT_LE(a.rate_dps - from_dps, max_change * (1 + 1e-6) + 0.01) << "the rate rose faster than the acceleration limit";
      EXPECT_LE(a.rate_dps, ph.rate_dps + 0.01) << "overshoot";
      EXPECT_GE(a.rate_dps, from_dps - 0.01);
      EXPECT_LE(std::abs(a.accel_dps2), ph.accel_eff_dps2 * 1.001);
      if (!reached && a.rate_dps >= ph.rate_dps - 0.01) {
        reached = true;
        steps_to_reach = after - c0;  // an upper bound of the steps from the command to this snapshot
      }
      return a.has(c3::AtRate);
    });
    ASSERT_TRUE(settled) << "AtRate never set; rate " << a.rate_dps;
    EXPECT_TRUE(reached);
    // Reaching the rate can never take fewer steps than the acceleration allows.
    const double min_steps = (ph.rate_dps - 0.01 - from_dps) / ph.accel_eff_dps2 / kStep_s;
    EXPECT_GE(steps_to_reach + 1.0, min_steps) << "reached " << ph.rate_dps << " °/s after only " << steps_to_reach << " steps";
    EXPECT_NEAR(a.rate_dps, ph.rate_dps, 0.01);
    EXPECT_TRUE(a.has(c3::Moving));
    EXPECT_TRUE(a.has(c3::Enabled));
    EXPECT_EQ(a.mode, static_cast<std::uint16_t>(AxisMode::Rate));
    EXPECT_EQ(read_global(*raw).state, state_of(TableState::Moving));
    EXPECT_NEAR(core::radps_to_dps(emu->axis_truth(0).rate_radps), ph.rate_dps, 0.01);
    from_dps = ph.rate_dps;
  }

  // The position integrates the rate: 250 °/s for ≥ 0.1 s of simulated time moves it by ≥ 25°.
  // Cycle counts read around each position bracket the step it was taken at.
  const std::uint32_t ca = read_global(*raw).cycles;
  const double p0 = read_axis(*raw, kInner).position_deg();
  const std::uint32_t cb = read_global(*raw).cycles;
  ASSERT_TRUE(wait_for([&] { return read_global(*raw).cycles > cb + 100; }));
  const std::uint32_t cc = read_global(*raw).cycles;
  const double p1 = read_axis(*raw, kInner).position_deg();
  const std::uint32_t cd = read_global(*raw).cycles;
  EXPECT_GE(p1 - p0, 250.0 * (cc - cb) * kStep_s * 0.999);
  EXPECT_LE(p1 - p0, 250.0 * (cd - ca) * kStep_s * 1.001);

  // Stop: back to rest at the axis' maximum deceleration, still enabled.
  ASSERT_EQ(raw->axis(kInner, c3::Stop), c3::Ok);
  const AxisRegs stopped = wait_axis(kInner, [](const AxisRegs& r) { return !r.has(c3::Moving) && r.rate_dps == 0.0; });
  EXPECT_TRUE(stopped.has(c3::Enabled));
  EXPECT_FALSE(stopped.has(c3::AtRate));
}

TEST_F(TurntableEmulatorRaw, RateAboveAxisLimitRefusedWithLimitExceeded) {
  ASSERT_NO_FATAL_FAILURE(start());
  long_watchdog();
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kInner));
  ASSERT_EQ(raw->axis(kMiddle, c3::Enable), c3::Ok);
  ASSERT_EQ(raw->axis(kOuter, c3::Enable), c3::Ok);

  // §6.3.1 limits: inner 400, middle 250, outer 180 °/s, in both directions.
  EXPECT_EQ(raw->go_rate(kInner, 400.5f), c3::LimitExceeded);
  EXPECT_EQ(raw->ir(c3::IR_CMD_RESULT), c3::LimitExceeded);
  EXPECT_EQ(raw->go_rate(kMiddle, -250.5f), c3::LimitExceeded);
  EXPECT_EQ(raw->go_rate(kOuter, 181.0f), c3::LimitExceeded);
  EXPECT_EQ(go_position(*raw, kOuter, 10.0f, 200.0f), c3::LimitExceeded);  // a move's speed is limited too

  // Refused commands leave every axis at rest, in the mode it had.
  const std::uint32_t c0 = read_global(*raw).cycles;
  ASSERT_TRUE(wait_for([&] { return read_global(*raw).cycles > c0 + 200; }));
  for (int n : {kInner, kMiddle, kOuter}) {
    const AxisRegs a = read_axis(*raw, n);
    EXPECT_EQ(a.rate_dps, 0.0) << "axis " << n;
    EXPECT_FALSE(a.has(c3::Moving)) << "axis " << n;
    EXPECT_EQ(a.mode, static_cast<std::uint16_t>(AxisMode::Position)) << "axis " << n;
    EXPECT_EQ(a.position_deg(), 0.0) << "axis " << n;
    EXPECT_NEAR(emu->axis_truth(n - 1).rate_radps, 0.0, 1e-12);
  }

  // Exactly at the limit is allowed.
  ASSERT_EQ(raw->go_rate(kOuter, -180.0f), c3::Ok);
  EXPECT_EQ(raw->ir(c3::IR_CMD_RESULT), c3::Ok);
  const AxisRegs at = wait_axis(kOuter, [](const AxisRegs& r) { return r.has(c3::AtRate); });
  EXPECT_NEAR(at.rate_dps, -180.0, 0.01);

  // A rate limit lowered by a client takes effect at the next command; a refused Go
  // leaves the running axis alone.
  raw->write_f32(c3::axis_base(kOuter) + c3::HR_RATE_LIMIT, 100.0f);
  EXPECT_EQ(raw->go_rate(kOuter, 150.0f), c3::LimitExceeded);
  EXPECT_NEAR(read_axis(*raw, kOuter).rate_dps, -180.0, 0.01);
  EXPECT_EQ(raw->go_rate(kOuter, 100.0f), c3::Ok);
  wait_axis(kOuter, [](const AxisRegs& r) { return r.has(c3::AtRate) && std::abs(r.rate_dps - 100.0) < 0.01; });

  // A limit written above the hardware's is clamped to the hardware's.
  raw->write_f32(c3::axis_base(kMiddle) + c3::HR_RATE_LIMIT, 1000.0f);
  EXPECT_EQ(raw->go_rate(kMiddle, 300.0f), c3::LimitExceeded);
  EXPECT_EQ(read_axis(*raw, kMiddle).rate_dps, 0.0);
}

TEST_F(TurntableEmulatorRaw, PositionModeSettlesWithinInPositionWindow) {
  ASSERT_NO_FATAL_FAILURE(start());
  long_watchdog();
  const double window_deg = 0.0005;  // the emulator's default IN_POSITION_WINDOW
  for (int n : {kInner, kOuter}) {
    const std::uint16_t w[2] = {raw->hr(c3::axis_base(n) + c3::HR_IN_POSITION_WINDOW), raw->hr(c3::axis_base(n) + c3::HR_IN_POSITION_WINDOW + 1)};
    ASSERT_NEAR(c3::decode_f32(w, c3::WordOrder::ABCD), window_deg, 1e-9);
  }

  struct Move { int axis; float target_deg, speed_dps; std::int32_t turns, udeg; };
  // Negative targets land in the previous turn; targets beyond 360° count whole turns.
  for (const Move mv : {Move{kOuter, -45.0f, 90.0f, -1, 315'000'000}, Move{kInner, 725.5f, 400.0f, 2, 5'500'000}}) {
    ASSERT_NO_FATAL_FAILURE(raw->prepare(mv.axis));
    ASSERT_EQ(go_position(*raw, mv.axis, mv.target_deg, mv.speed_dps), c3::Ok);
    bool saw_in_position_early = false;
    double max_speed = 0;
    const AxisRegs a = wait_axis(mv.axis, [&](const AxisRegs& r) {
      max_speed = std::max(max_speed, std::abs(r.rate_dps));
      // InPosition is never reported outside the window.
      if (r.has(c3::InPosition) && std::abs(r.position_deg() - mv.target_deg) > window_deg + 1e-6) saw_in_position_early = true;
      return r.has(c3::InPosition);
    });
    ASSERT_TRUE(a.has(c3::InPosition));
    EXPECT_FALSE(saw_in_position_early);
    EXPECT_LE(max_speed, mv.speed_dps * (1 + 1e-6)) << "the move exceeded its speed";
    EXPECT_NEAR(a.position_deg(), mv.target_deg, window_deg);
    EXPECT_EQ(a.turns, mv.turns);
    EXPECT_NEAR(a.udeg, mv.udeg, 1);
    EXPECT_NEAR(a.pos_f32_deg, mv.target_deg, 1e-3);
    EXPECT_LE(std::abs(a.pos_error_deg), window_deg);
    EXPECT_LE(std::abs(a.rate_dps), 0.01);
    EXPECT_FALSE(a.has(c3::Moving));
    EXPECT_EQ(a.mode, static_cast<std::uint16_t>(AxisMode::Position));
    EXPECT_NEAR(core::rad_to_deg(emu->axis_truth(mv.axis - 1).position_rad), mv.target_deg, window_deg);
    // It stays there.
    const std::uint32_t c0 = read_global(*raw).cycles;
    ASSERT_TRUE(wait_for([&] { return read_global(*raw).cycles > c0 + 200; }));
    const AxisRegs later = read_axis(*raw, mv.axis);
    EXPECT_TRUE(later.has(c3::InPosition));
    EXPECT_EQ(later.udeg, a.udeg);
    EXPECT_EQ(later.turns, a.turns);
  }
  EXPECT_EQ(read_global(*raw).state, state_of(TableState::Ready));
}

TEST_F(TurntableEmulatorRaw, HeartbeatWatchdogExpiryStopsTable) {
  ASSERT_NO_FATAL_FAILURE(start());
  constexpr int kWatchdogMs = 600;
  raw->write(c3::HR_WATCHDOG_MS, kWatchdogMs);
  raw->heartbeat();
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kInner));
  raw->heartbeat();
  ASSERT_EQ(raw->go_rate(kInner, 100.0f), c3::Ok);

  // With a live heartbeat the table keeps running.
  auto last_hb_sent = std::chrono::steady_clock::now();
  AxisRegs a;
  const bool at_rate = wait_for([&] {
    last_hb_sent = std::chrono::steady_clock::now();
    raw->heartbeat();
    a = read_axis(*raw, kInner);
    EXPECT_FALSE(read_global(*raw).has(c3::WatchdogTripped)) << "tripped although the heartbeat is alive";
    std::this_thread::sleep_for(10ms);
    return a.has(c3::AtRate);
  });
  ASSERT_TRUE(at_rate);

  // Heartbeat stops: after WATCHDOG_MS the table brakes and latches a watchdog fault.
  GlobalRegs g;
  ASSERT_TRUE(wait_for([&] {
    g = read_global(*raw);
    return g.has(c3::WatchdogTripped);
  }, 5000ms));
  const auto tripped_after = std::chrono::steady_clock::now() - last_hb_sent;
  EXPECT_GE(tripped_after, std::chrono::milliseconds(kWatchdogMs - 50)) << "the watchdog tripped before WATCHDOG_MS";
  EXPECT_EQ(g.fault, c3::Watchdog);
  EXPECT_EQ(g.state, state_of(TableState::Fault));

  const AxisRegs stopped = wait_axis(kInner, [](const AxisRegs& r) { return !r.has(c3::Moving) && r.rate_dps == 0.0; });
  EXPECT_TRUE(stopped.has(c3::Fault));
  EXPECT_EQ(stopped.fault, c3::Watchdog);
  EXPECT_TRUE(stopped.has(c3::Enabled)) << "WATCHDOG_ACTION 0 brakes and holds";
  EXPECT_FALSE(stopped.has(c3::AtRate));
  EXPECT_NEAR(emu->axis_truth(0).rate_radps, 0.0, 1e-12);

  // Latched: motion is refused, an axis reset is not enough, the global reset clears it.
  raw->heartbeat();
  EXPECT_EQ(raw->go_rate(kInner, 10.0f), c3::Faulted);
  EXPECT_EQ(raw->axis(kInner, c3::ResetFault), c3::Faulted);
  EXPECT_TRUE(read_global(*raw).has(c3::WatchdogTripped));
  EXPECT_EQ(raw->global(c3::ResetFaults), c3::Ok);
  g = read_global(*raw);
  EXPECT_FALSE(g.has(c3::WatchdogTripped));
  EXPECT_EQ(g.fault, c3::NoFault);
  EXPECT_FALSE(read_axis(*raw, kInner).has(c3::Fault));
  raw->heartbeat();
  EXPECT_EQ(raw->go_rate(kInner, 10.0f), c3::Ok);
}

TEST_F(TurntableEmulatorRaw, WatchdogActionDisableBrakesAndDisables) {
  ASSERT_NO_FATAL_FAILURE(start());
  raw->write(c3::HR_WATCHDOG_MS, 300);
  raw->write(c3::HR_WATCHDOG_ACTION, 1);
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kMiddle));
  raw->heartbeat();
  ASSERT_EQ(raw->go_rate(kMiddle, -120.0f), c3::Ok);
  // No heartbeat from here on.
  ASSERT_TRUE(wait_for([&] { return read_global(*raw).has(c3::WatchdogTripped); }));
  const AxisRegs a = wait_axis(kMiddle, [](const AxisRegs& r) { return !r.has(c3::Enabled); });
  EXPECT_FALSE(a.has(c3::Moving));
  EXPECT_EQ(a.rate_dps, 0.0);
  EXPECT_EQ(a.mode, static_cast<std::uint16_t>(AxisMode::Off));
}

TEST_F(TurntableEmulatorRaw, DroppedConnectionWhileMovingStopsTable) {
  ASSERT_NO_FATAL_FAILURE(start());
  long_watchdog();
  RawClient observer(emu->port());  // the emulator serves several clients at once
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kInner));
  ASSERT_EQ(raw->go_rate(kInner, 200.0f), c3::Ok);
  ASSERT_TRUE(wait_for([&] { return read_axis(observer, kInner).has(c3::AtRate); }));
  EXPECT_FALSE(read_global(observer).has(c3::WatchdogTripped));

  raw->close();  // the controlling client goes away while the table moves
  ASSERT_TRUE(wait_for([&] { return read_global(observer).has(c3::WatchdogTripped); }));
  ASSERT_TRUE(wait_for([&] {
    const AxisRegs a = read_axis(observer, kInner);
    return !a.has(c3::Moving) && a.rate_dps == 0.0;
  }));
  EXPECT_EQ(read_axis(observer, kInner).fault, c3::Watchdog);
}

TEST_F(TurntableEmulatorRaw, SoftEStopStopsAndDisablesEveryAxis) {
  ASSERT_NO_FATAL_FAILURE(start());
  long_watchdog();
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kInner));
  ASSERT_EQ(raw->axis(kMiddle, c3::Enable), c3::Ok);
  ASSERT_EQ(raw->go_rate(kInner, 300.0f), c3::Ok);
  ASSERT_EQ(raw->go_rate(kMiddle, -150.0f), c3::Ok);
  wait_axis(kInner, [](const AxisRegs& r) { return r.has(c3::AtRate); });
  wait_axis(kMiddle, [](const AxisRegs& r) { return r.has(c3::AtRate); });

  ASSERT_EQ(raw->global(c3::SoftEStop), c3::Ok);
  GlobalRegs g = read_global(*raw);
  EXPECT_TRUE(g.has(c3::EStopActive));
  EXPECT_EQ(g.state, state_of(TableState::EStop));
  EXPECT_EQ(g.fault, c3::EStop);
  for (int n : {kInner, kMiddle}) {
    const AxisRegs a = wait_axis(n, [](const AxisRegs& r) { return !r.has(c3::Enabled); });
    EXPECT_FALSE(a.has(c3::Moving));
    EXPECT_EQ(a.rate_dps, 0.0);
    EXPECT_NEAR(emu->axis_truth(n - 1).rate_radps, 0.0, 1e-12);
  }
  // Nothing moves while the e-stop is active.
  EXPECT_EQ(raw->axis(kInner, c3::Enable), c3::Rejected);
  EXPECT_EQ(raw->go_rate(kInner, 10.0f), c3::Rejected);
  EXPECT_EQ(raw->global(c3::InterlockClose), c3::Rejected);
  EXPECT_EQ(read_global(*raw).state, state_of(TableState::EStop));

  // Reset, then the table can be prepared and run again.
  ASSERT_EQ(raw->global(c3::ResetFaults), c3::Ok);
  g = read_global(*raw);
  EXPECT_FALSE(g.has(c3::EStopActive));
  EXPECT_NE(g.state, state_of(TableState::EStop));
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kInner));
  EXPECT_EQ(raw->go_rate(kInner, 20.0f), c3::Ok);
  wait_axis(kInner, [](const AxisRegs& r) { return r.has(c3::AtRate); });

  // The fault panel's soft e-stop does the same.
  emu->inject(TableFault::SoftEStop);
  EXPECT_TRUE(read_global(*raw).has(c3::EStopActive));
  wait_axis(kInner, [](const AxisRegs& r) { return !r.has(c3::Enabled) && r.rate_dps == 0.0; });
}

TEST_F(TurntableEmulatorRaw, HardwareEStopLatchesUntilCircuitClosedAndReset) {
  ASSERT_NO_FATAL_FAILURE(start());
  long_watchdog();
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kOuter));
  ASSERT_EQ(raw->go_rate(kOuter, 90.0f), c3::Ok);
  wait_axis(kOuter, [](const AxisRegs& r) { return r.has(c3::AtRate); });

  emu->inject(TableFault::HardwareEStop);
  EXPECT_TRUE(read_global(*raw).has(c3::EStopActive));
  wait_axis(kOuter, [](const AxisRegs& r) { return !r.has(c3::Enabled) && r.rate_dps == 0.0; });
  EXPECT_EQ(raw->global(c3::ResetFaults), c3::Rejected) << "the circuit is still open";
  emu->clear(TableFault::HardwareEStop);
  EXPECT_TRUE(read_global(*raw).has(c3::EStopActive)) << "latched until reset";
  EXPECT_EQ(raw->axis(kOuter, c3::Enable), c3::Rejected);
  EXPECT_EQ(raw->global(c3::ResetFaults), c3::Ok);
  EXPECT_FALSE(read_global(*raw).has(c3::EStopActive));
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kOuter));
}

/// What the plate-motion handler saw, shared with the physics thread.
struct MotionLog {
  std::mutex m;
  std::vector<PlateMotion> recent;  // the last few steps
  std::uint64_t count = 0;
  std::uint64_t bad_time_steps = 0;
  navcal::core::GpsTimeNs last_t = 0;
  double max_dt_error = 0;

  void operator()(const PlateMotion& pm) {
    std::lock_guard lock(m);
    if (count > 0 && pm.t - last_t != static_cast<navcal::core::GpsTimeNs>(std::llround(kStep_s * 1e9))) ++bad_time_steps;
    max_dt_error = std::max(max_dt_error, std::abs(pm.dt_s - kStep_s));
    last_t = pm.t;
    ++count;
    recent.push_back(pm);
    if (recent.size() > 200) recent.erase(recent.begin(), recent.begin() + 100);
  }
  std::uint64_t seen() {
    std::lock_guard lock(m);
    return count;
  }
  std::vector<PlateMotion> snapshot() {
    std::lock_guard lock(m);
    return recent;
  }
};

TEST_F(TurntableEmulatorRaw, GimbalAttitudeAndPlateRateMatchCommandedAngles) {
  TurntableEmulatorConfig cfg;
  cfg.rate_ripple_relative = 0;  // compare rates exactly
  auto log = std::make_shared<MotionLog>();
  ASSERT_NO_FATAL_FAILURE(start(cfg, [log](const PlateMotion& pm) { (*log)(pm); }));
  long_watchdog();
  ASSERT_NO_FATAL_FAILURE(raw->prepare(kInner));
  ASSERT_EQ(raw->axis(kMiddle, c3::Enable), c3::Ok);
  ASSERT_EQ(raw->axis(kOuter, c3::Enable), c3::Ok);

  const double inner = core::deg_to_rad(30), middle = core::deg_to_rad(45), outer = core::deg_to_rad(60);
  ASSERT_EQ(go_position(*raw, kInner, 30.0f, 100.0f), c3::Ok);
  ASSERT_EQ(go_position(*raw, kMiddle, 45.0f, 100.0f), c3::Ok);
  ASSERT_EQ(go_position(*raw, kOuter, 60.0f, 100.0f), c3::Ok);
  for (int n : {kInner, kMiddle, kOuter}) wait_axis(n, [](const AxisRegs& r) { return r.has(c3::InPosition); });
  const std::uint64_t n0 = log->seen();
  ASSERT_TRUE(wait_for([&] { return log->seen() > n0 + 20; }));

  // C_plate_n = Rz(outer)·Rx(middle)·Rz(inner).
  const Eigen::Matrix3d C_expected = rz(outer) * rx(middle) * rz(inner);
  {
    const PlateMotion pm = log->snapshot().back();
    EXPECT_LT((pm.C_plate_n - C_expected).cwiseAbs().maxCoeff(), 1e-9) << "C_plate_n =\n" << pm.C_plate_n << "\nexpected\n" << C_expected;
    EXPECT_LT(pm.omega_np_p_radps.norm(), 1e-9) << "the plate is at rest";
    // The plate's z axis is tilted by the middle angle about the outer-rotated east axis.
    const Eigen::Vector3d z_plate = pm.C_plate_n.col(2);
    EXPECT_NEAR(std::acos(z_plate.z()), middle, 1e-9);
  }

  // Outer axis at +20 °/s (counter-clockwise seen from above): the plate rate is the
  // earth-vertical rate seen in plate axes, and only the outer angle changes.
  const double w_outer = core::dps_to_radps(20);
  ASSERT_EQ(raw->go_rate(kOuter, 20.0f), c3::Ok);
  wait_axis(kOuter, [](const AxisRegs& r) { return r.has(c3::AtRate); });
  const std::uint64_t n1 = log->seen();
  ASSERT_TRUE(wait_for([&] { return log->seen() > n1 + 50; }));
  {
    const auto steps = log->snapshot();
    ASSERT_GE(steps.size(), 50u);
    double prev_angle = 0;
    for (std::size_t k = steps.size() - 50; k < steps.size(); ++k) {
      const PlateMotion& pm = steps[k];
      const Eigen::Vector3d expected = pm.C_plate_n.transpose() * Eigen::Vector3d(0, 0, w_outer);
      EXPECT_LT((pm.omega_np_p_radps - expected).norm(), 1e-7) << "ω =" << pm.omega_np_p_radps.transpose() << ", expected " << expected.transpose();
      const Eigen::Matrix3d R_outer = pm.C_plate_n * (rx(middle) * rz(inner)).transpose();
      EXPECT_LT((R_outer.col(2) - Eigen::Vector3d::UnitZ()).norm(), 1e-9) << "only the outer (vertical) angle may change";
      const double angle = std::atan2(R_outer(1, 0), R_outer(0, 0));
      if (k > steps.size() - 50) {
        double d = angle - prev_angle;
        if (d < -core::kPi) d += 2 * core::kPi;
        EXPECT_NEAR(d, w_outer * pm.dt_s, 1e-9) << "the outer angle advances counter-clockwise at the set rate";
      }
      prev_angle = angle;
    }
  }

  // Inner axis at −50 °/s as well: ω_p = C_plate_nᵀ·(0, 0, ω_outer) + (0, 0, ω_inner).
  const double w_inner = core::dps_to_radps(-50);
  ASSERT_EQ(raw->go_rate(kInner, -50.0f), c3::Ok);
  wait_axis(kInner, [](const AxisRegs& r) { return r.has(c3::AtRate); });
  const std::uint64_t n2 = log->seen();
  ASSERT_TRUE(wait_for([&] { return log->seen() > n2 + 50; }));
  {
    const auto steps = log->snapshot();
    for (std::size_t k = steps.size() - 50; k < steps.size(); ++k) {
      const PlateMotion& pm = steps[k];
      const Eigen::Vector3d expected = pm.C_plate_n.transpose() * Eigen::Vector3d(0, 0, w_outer) + Eigen::Vector3d(0, 0, w_inner);
      // The mean over one step of a rate that turns with the inner axis: error ~ |ω_o|·|ω_i|·dt/2.
      EXPECT_LT((pm.omega_np_p_radps - expected).norm(), 1e-3) << "ω =" << pm.omega_np_p_radps.transpose() << ", expected " << expected.transpose();
      EXPECT_NEAR(pm.omega_np_p_radps.z(), expected.z(), 1e-3);
    }
  }
  // At rest again, at new angles: the attitude is the new one (not the last
  // standing still's), the same matrix step after step, and the rate zero.
  ASSERT_EQ(go_position(*raw, kInner, 90.0f, 100.0f), c3::Ok);
  ASSERT_EQ(go_position(*raw, kOuter, 120.0f, 100.0f), c3::Ok);
  for (int n : {kInner, kOuter}) wait_axis(n, [](const AxisRegs& r) { return r.has(c3::InPosition); });
  const std::uint64_t n3 = log->seen();
  ASSERT_TRUE(wait_for([&] { return log->seen() > n3 + 20; }));
  {
    const auto steps = log->snapshot();
    const Eigen::Matrix3d C_rest = rz(core::deg_to_rad(120)) * rx(middle) * rz(core::deg_to_rad(90));
    for (std::size_t k = steps.size() - 10; k < steps.size(); ++k) {
      EXPECT_LT((steps[k].C_plate_n - C_rest).cwiseAbs().maxCoeff(), 1e-9) << "step " << k;
      EXPECT_EQ(steps[k].C_plate_n, steps[k - 1].C_plate_n) << "standing still, step " << k;
      EXPECT_LT(steps[k].omega_np_p_radps.norm(), 1e-9);
    }
  }
  std::lock_guard lock(log->m);
  EXPECT_EQ(log->bad_time_steps, 0u) << "plate motion must arrive once per physics step, in time order";
  EXPECT_LT(log->max_dt_error, 1e-12);
}

}  // namespace
