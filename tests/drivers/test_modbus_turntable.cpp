// The ModbusTurntable driver against the CALTT-3 emulator over real Modbus TCP
// on 127.0.0.1 (OS-assigned port). A RawClient plays the outside tool that
// watches the same table.
#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

#include "navcal/core/units.hpp"
#include "navcal/drivers/caltt3.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/emulators/turntable_emulator.hpp"
#include "navcal/drivers/modbus_turntable.hpp"
#include "navcal/drivers/turntable.hpp"
#include "test_turntable_support.hpp"

namespace {

using namespace std::chrono_literals;
using navcal::core::deg_to_rad;
using navcal::core::dps_to_radps;
using navcal::core::rad_to_deg;
using navcal::core::radps_to_dps;
using navcal::drivers::AxisMode;
using navcal::drivers::DeviceError;
using navcal::drivers::LinkState;
using navcal::drivers::ModbusTurntable;
using navcal::drivers::ModbusTurntableConfig;
using navcal::drivers::TableAxis;
using navcal::drivers::TableSafeGuard;
using navcal::drivers::TableState;
using navcal::drivers::TurntableStatus;
using navcal::drivers::emulators::TableFault;
using navcal::drivers::emulators::TurntableEmulator;
using navcal::drivers::emulators::TurntableEmulatorConfig;
using navcal::test::RawClient;
using navcal::test::wait_for;
namespace c3 = navcal::drivers::caltt3;

constexpr TableAxis kAll[] = {TableAxis::Inner, TableAxis::Middle, TableAxis::Outer};
constexpr double kAtRateWindow_radps = dps_to_radps(0.01);
constexpr double kInPositionWindow_rad = deg_to_rad(0.0005);

int idx(TableAxis a) { return static_cast<int>(a) - 1; }

/// Runs `f`, expects a DeviceError from it, and returns its message.
template <class F>
std::string device_error_of(F&& f) {
  try {
    f();
  } catch (const DeviceError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected a DeviceError, got: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected a DeviceError, nothing was thrown";
  return {};
}

class ModbusTurntableDriver : public ::testing::Test {
 protected:
  /// The driver's defaults, with a response timeout that tolerates a loaded 2-core
  /// machine (tests that wait out timeouts on purpose set a shorter one).
  static ModbusTurntableConfig driver_config(int response_timeout_ms = 1000) {
    ModbusTurntableConfig c;
    c.response_timeout_ms = response_timeout_ms;
    return c;
  }

  /// Start an emulator on an OS-assigned port and make a driver for it (not connected).
  void start(TurntableEmulatorConfig ecfg = {}, ModbusTurntableConfig dcfg = driver_config()) {
    emu = std::make_unique<TurntableEmulator>(ecfg, clock);
    emu->start();
    ASSERT_GT(emu->port(), 0);
    dcfg.host = "127.0.0.1";
    dcfg.port = emu->port();
    table = std::make_unique<ModbusTurntable>(dcfg);
  }

  RawClient& raw() {
    if (!raw_) raw_ = std::make_unique<RawClient>(emu->port());
    return *raw_;
  }
  void new_raw() {
    raw_.reset();
    raw_ = std::make_unique<RawClient>(emu->port());
  }

  /// Poll the driver's status until `pred` holds.
  template <class P>
  TurntableStatus wait_status(P pred, std::chrono::milliseconds timeout = 5000ms) {
    TurntableStatus s;
    const bool ok = wait_for([&] {
      s = table->status();
      return pred(s);
    }, timeout);
    EXPECT_TRUE(ok) << "status did not reach the expected state (state " << static_cast<int>(s.state) << ")";
    return s;
  }

  static bool at_rest(const TurntableStatus& s) {
    for (const auto& a : s.axes)
      if (a.moving || a.rate_radps != 0.0) return false;
    return true;
  }
  bool truth_at_rest() const {
    for (int i = 0; i < 3; ++i)
      if (emu->axis_truth(i).rate_radps != 0.0) return false;
    return true;
  }

  std::shared_ptr<navcal::drivers::emulators::VirtualClock> clock = navcal::test::fast_clock(20.0);
  std::unique_ptr<TurntableEmulator> emu;
  std::unique_ptr<ModbusTurntable> table;
  std::unique_ptr<RawClient> raw_;
};

TEST_F(ModbusTurntableDriver, ConnectReadsStateLimitsAndStopsFirst) {
  TurntableEmulatorConfig ecfg;
  ecfg.rate_limit_dps[0] = 300;  // not the §6.3.1 defaults: the driver must read them from the table
  ecfg.rate_limit_dps[1] = 200;
  ecfg.rate_limit_dps[2] = 150;
  ASSERT_NO_FATAL_FAILURE(start(ecfg));

  // Before connect(): not connected, everything refused, stop_all harmless.
  EXPECT_EQ(table->link_state(), LinkState::Disconnected);
  EXPECT_NE(device_error_of([&] { table->status(); }).find("not connected"), std::string::npos);
  EXPECT_NE(device_error_of([&] { table->prepare(TableAxis::Inner); }).find("not connected"), std::string::npos);
  table->stop_all();
  EXPECT_EQ(table->name(), "turntable " + emu->endpoint());

  // An outside tool has the inner axis turning when the driver connects.
  raw().write(c3::HR_WATCHDOG_MS, 60000);
  ASSERT_NO_FATAL_FAILURE(raw().prepare(1));
  ASSERT_EQ(raw().go_rate(1, 100.0f), c3::Ok);
  ASSERT_TRUE(wait_for([&] { return std::abs(radps_to_dps(emu->axis_truth(0).rate_radps) - 100.0) < 0.01; }));
  const std::uint16_t ack_before = raw().ir(c3::IR_CMD_ACK_SEQ);

  table->connect();
  EXPECT_EQ(table->link_state(), LinkState::Connected);
  // Exactly one command on connect, STOP, and it was obeyed.
  EXPECT_EQ(raw().ir(c3::IR_CMD_ACK_SEQ), static_cast<std::uint16_t>(ack_before + 1));
  EXPECT_EQ(raw().ir(c3::IR_CMD_RESULT), c3::Ok);
  ASSERT_TRUE(wait_for([&] { return truth_at_rest(); }));
  // One poll reads the global and the axis blocks in separate transactions: wait for a
  // snapshot taken wholly after the stop.
  const TurntableStatus s = wait_status([](const TurntableStatus& st) {
    return at_rest(st) && st.cycle_count > 0 && st.state == TableState::Ready && st.interlock_closed && st.axis(TableAxis::Inner).enabled;
  });
  EXPECT_FALSE(s.watchdog_tripped);
  EXPECT_FALSE(s.estop);

  EXPECT_NEAR(radps_to_dps(table->rate_limit_radps(TableAxis::Inner)), 300.0, 1e-4);
  EXPECT_NEAR(radps_to_dps(table->rate_limit_radps(TableAxis::Middle)), 200.0, 1e-4);
  EXPECT_NEAR(radps_to_dps(table->rate_limit_radps(TableAxis::Outer)), 150.0, 1e-4);

  // The driver configured the watchdog and keeps the heartbeat going.
  EXPECT_EQ(raw().hr(c3::HR_WATCHDOG_MS), 500);  // twelve poll periods at 25 Hz, at least 500 ms
  const std::uint16_t hb = raw().hr(c3::HR_HEARTBEAT_IN);
  EXPECT_TRUE(wait_for([&] { return raw().hr(c3::HR_HEARTBEAT_IN) != hb; }, 3000ms));
  const std::uint32_t cycles = table->status().cycle_count;
  EXPECT_TRUE(wait_for([&] { return table->status().cycle_count > cycles; }, 3000ms)) << "the poll thread refreshes the status";

  // connect() again is a no-op; a second driver on a dead port reports why it cannot connect.
  table->connect();
  EXPECT_EQ(table->link_state(), LinkState::Connected);
  TurntableEmulator other(TurntableEmulatorConfig{}, clock);
  other.start();
  const int dead_port = other.port();
  other.stop();
  ModbusTurntableConfig dcfg;
  dcfg.port = dead_port;
  ModbusTurntable nowhere(dcfg);
  const std::string msg = device_error_of([&] { nowhere.connect(); });
  EXPECT_NE(msg.find("turntable 127.0.0.1:" + std::to_string(dead_port) + ": cannot connect"), std::string::npos) << msg;
  EXPECT_EQ(nowhere.link_state(), LinkState::Disconnected);
}

TEST_F(ModbusTurntableDriver, PrepareAndRunRateReachesRate) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  const std::string not_ready = device_error_of([&] { table->run_rate(TableAxis::Inner, dps_to_radps(90), deg_to_rad(450)); });
  EXPECT_NE(not_ready.find("prepare()"), std::string::npos) << not_ready;

  table->prepare(TableAxis::Inner);
  TurntableStatus s = wait_status([](const TurntableStatus& st) {
    return st.axis(TableAxis::Inner).enabled && st.interlock_closed && st.state == TableState::Ready;
  });
  EXPECT_NE(device_error_of([&] { table->run_rate(TableAxis::Inner, dps_to_radps(90), 0.0); }).find("acceleration limit must be positive"),
            std::string::npos);

  const double rate = dps_to_radps(90);
  table->run_rate(TableAxis::Inner, rate, deg_to_rad(450));
  s = wait_status([](const TurntableStatus& st) { return st.axis(TableAxis::Inner).at_rate; });
  const auto& a = s.axis(TableAxis::Inner);
  EXPECT_NEAR(a.rate_radps, rate, kAtRateWindow_radps);
  EXPECT_EQ(a.mode, AxisMode::Rate);
  EXPECT_TRUE(a.moving);
  EXPECT_EQ(s.state, TableState::Moving);
  EXPECT_NEAR(emu->axis_truth(0).rate_radps, rate, kAtRateWindow_radps);
  // The acceleration limit reached the table.
  const std::uint16_t acc[2] = {raw().hr(c3::axis_base(1) + c3::HR_ACCEL_LIMIT), raw().hr(c3::axis_base(1) + c3::HR_ACCEL_LIMIT + 1)};
  EXPECT_NEAR(c3::decode_f32(acc, c3::WordOrder::ABCD), 450.0, 1e-3);
  // The other axes were not touched.
  EXPECT_FALSE(s.axis(TableAxis::Middle).enabled);
  EXPECT_FALSE(s.axis(TableAxis::Outer).enabled);

  // The reported position follows the motion (full-resolution registers).
  const double p0 = table->status().axis(TableAxis::Inner).position_rad;
  EXPECT_TRUE(wait_for([&] { return table->status().axis(TableAxis::Inner).position_rad > p0 + deg_to_rad(10); }));

  // A new rate replaces the old one, in the other direction.
  table->run_rate(TableAxis::Inner, -rate / 2, deg_to_rad(1000));
  s = wait_status([&](const TurntableStatus& st) {
    return st.axis(TableAxis::Inner).at_rate && std::abs(st.axis(TableAxis::Inner).rate_radps + rate / 2) < kAtRateWindow_radps;
  });
}

TEST_F(ModbusTurntableDriver, MoveToSettlesAtTarget) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  struct Move { TableAxis axis; double target_deg, speed_dps; };
  for (const Move mv : {Move{TableAxis::Outer, -45.0, 90.0}, Move{TableAxis::Inner, 400.0, 300.0}, Move{TableAxis::Middle, 12.25, 60.0}}) {
    table->prepare(mv.axis);
    const double target = deg_to_rad(mv.target_deg);
    table->move_to(mv.axis, target, dps_to_radps(mv.speed_dps), deg_to_rad(200));
    const TurntableStatus s = wait_status([&](const TurntableStatus& st) { return st.axis(mv.axis).in_position; });
    const auto& a = s.axis(mv.axis);
    EXPECT_NEAR(a.position_rad, target, kInPositionWindow_rad) << rad_to_deg(a.position_rad) << "°";
    EXPECT_LE(std::abs(a.position_error_rad), kInPositionWindow_rad);
    EXPECT_LE(std::abs(a.rate_radps), kAtRateWindow_radps);
    EXPECT_FALSE(a.moving);
    EXPECT_EQ(a.mode, AxisMode::Position);
    // The driver's reading agrees with the emulator's truth to the µ° of the registers.
    EXPECT_NEAR(a.position_rad, emu->axis_truth(idx(mv.axis)).position_rad, deg_to_rad(2e-6));
  }
  // A move needs a speed.
  EXPECT_NE(device_error_of([&] { table->move_to(TableAxis::Outer, 0.0, 0.0, deg_to_rad(100)); }).find("positive rate"), std::string::npos);
}


TEST_F(ModbusTurntableDriver, MoveToChecksSoftLimitsAndSendsTheAccelerationLimit) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  table->prepare(TableAxis::Outer);
  // Soft limits set on the table after connect: read before the move.
  raw().write_f32(c3::axis_base(3) + c3::HR_SOFT_LIMIT_LO, -10.0f);
  raw().write_f32(c3::axis_base(3) + c3::HR_SOFT_LIMIT_HI, 10.0f);
  const std::uint16_t seq0 = raw().hr(c3::HR_CMD_SEQ);
  const std::string msg = device_error_of([&] { table->move_to(TableAxis::Outer, deg_to_rad(30), dps_to_radps(50), deg_to_rad(100)); });
  EXPECT_NE(msg.find("outer axis: target 30.000000° is outside the soft limits -10.000000° … 10.000000°"), std::string::npos) << msg;
  EXPECT_EQ(raw().hr(c3::HR_CMD_SEQ), seq0);  // nothing was sent
  EXPECT_NE(device_error_of([&] { table->move_to(TableAxis::Outer, deg_to_rad(5), dps_to_radps(50), 0.0); }).find("acceleration limit must be positive"),
            std::string::npos);

  // Inside the limits: the acceleration limit reaches the table, and the axis keeps to it.
  table->move_to(TableAxis::Outer, deg_to_rad(8), dps_to_radps(100), deg_to_rad(40));
  EXPECT_FLOAT_EQ(raw().hr_f32(c3::axis_base(3) + c3::HR_ACCEL_LIMIT), 40.0f);
  double peak_accel_dps2 = 0;
  const TurntableStatus s = wait_status([&](const TurntableStatus& st) {
    peak_accel_dps2 = std::max(peak_accel_dps2, std::abs(rad_to_deg(st.axis(TableAxis::Outer).accel_radps2)));
    return st.axis(TableAxis::Outer).in_position;
  });
  EXPECT_NEAR(rad_to_deg(s.axis(TableAxis::Outer).position_rad), 8.0, rad_to_deg(kInPositionWindow_rad));
  EXPECT_GT(peak_accel_dps2, 0.0);
  EXPECT_LE(peak_accel_dps2, 40.0 * 1.01);
  table->stop_all();
}
TEST_F(ModbusTurntableDriver, StopAllLeavesAllAxesAtRest) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  const double rates_dps[3] = {200.0, -120.0, 90.0};
  for (TableAxis ax : kAll) table->prepare(ax);
  for (TableAxis ax : kAll) table->run_rate(ax, dps_to_radps(rates_dps[idx(ax)]), deg_to_rad(2000));
  wait_status([](const TurntableStatus& st) {
    for (const auto& a : st.axes)
      if (!a.at_rate) return false;
    return true;
  });
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(radps_to_dps(emu->axis_truth(i).rate_radps), rates_dps[i], 0.01);

  table->stop_all();
  const TurntableStatus s = wait_status([](const TurntableStatus& st) { return at_rest(st) && st.state == TableState::Ready; });
  ASSERT_TRUE(wait_for([&] { return truth_at_rest(); }));
  for (const auto& a : s.axes) {
    EXPECT_TRUE(a.enabled) << "STOP brakes, it does not disable";
    EXPECT_FALSE(a.at_rate);
    EXPECT_EQ(a.rate_radps, 0.0);
  }
  EXPECT_FALSE(s.watchdog_tripped) << "the stop came from the command, not the watchdog";
  // At rest means the positions no longer change.
  double p[3];
  for (int i = 0; i < 3; ++i) p[i] = emu->axis_truth(i).position_rad;
  std::this_thread::sleep_for(100ms);  // 2 s of simulated time
  for (int i = 0; i < 3; ++i) EXPECT_EQ(emu->axis_truth(i).position_rad, p[i]) << "axis " << i;
}

TEST_F(ModbusTurntableDriver, RateAboveLimitRefusedBeforeAnythingIsSent) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  const std::uint16_t seq0 = raw().hr(c3::HR_CMD_SEQ), ack0 = raw().ir(c3::IR_CMD_ACK_SEQ);
  const std::uint16_t sp0 = raw().hr(c3::axis_base(1) + c3::HR_RATE_SETPOINT), sp1 = raw().hr(c3::axis_base(1) + c3::HR_RATE_SETPOINT + 1);
  const std::uint16_t mode0 = raw().hr(c3::axis_base(1) + c3::HR_MODE_REQ);

  // Refused on the driver's own check: the axis is not even prepared, and the
  // message is about the rate, not about readiness (nothing was asked of the table).
  std::string msg;
  try {
    table->run_rate(TableAxis::Inner, dps_to_radps(401), deg_to_rad(100));
    ADD_FAILURE() << "a rate above the limit was accepted";
  } catch (const DeviceError& e) {
    msg = e.what();
    EXPECT_EQ(e.device(), table->name());
  }
  EXPECT_EQ(msg, table->name() + ": inner axis: requested rate 401.000 °/s exceeds the table's rate limit of 400.000 °/s");
  msg = device_error_of([&] { table->run_rate(TableAxis::Middle, dps_to_radps(-251), deg_to_rad(100)); });
  EXPECT_NE(msg.find("middle axis: requested rate -251.000 °/s exceeds the table's rate limit of 250.000 °/s"), std::string::npos) << msg;
  msg = device_error_of([&] { table->move_to(TableAxis::Outer, deg_to_rad(30), dps_to_radps(181), deg_to_rad(100)); });
  EXPECT_NE(msg.find("outer axis: requested rate 181.000 °/s exceeds the table's rate limit of 180.000 °/s"), std::string::npos) << msg;
  msg = device_error_of([&] { table->run_rate(TableAxis::Inner, std::nan(""), deg_to_rad(100)); });
  EXPECT_NE(msg.find("not a number"), std::string::npos) << msg;

  // Nothing reached the table: no command transaction, no setpoint, no mode.
  EXPECT_EQ(raw().hr(c3::HR_CMD_SEQ), seq0);
  EXPECT_EQ(raw().ir(c3::IR_CMD_ACK_SEQ), ack0);
  EXPECT_EQ(raw().hr(c3::axis_base(1) + c3::HR_RATE_SETPOINT), sp0);
  EXPECT_EQ(raw().hr(c3::axis_base(1) + c3::HR_RATE_SETPOINT + 1), sp1);
  EXPECT_EQ(raw().hr(c3::axis_base(1) + c3::HR_MODE_REQ), mode0);
  EXPECT_EQ(raw().hr(c3::axis_base(3) + c3::HR_MODE_REQ), 0);

  // Exactly the limit is fine.
  table->prepare(TableAxis::Inner);
  table->run_rate(TableAxis::Inner, table->rate_limit_radps(TableAxis::Inner), deg_to_rad(1000));
  TurntableStatus s = wait_status([](const TurntableStatus& st) { return st.axis(TableAxis::Inner).at_rate; });
  EXPECT_NEAR(radps_to_dps(s.axis(TableAxis::Inner).rate_radps), 400.0, 0.01);

  // A limit lowered on the table itself since connect: the driver reads it
  // before the move and refuses without sending anything.
  raw().write_f32(c3::axis_base(1) + c3::HR_RATE_LIMIT, 100.0f);
  const std::uint16_t seq1 = raw().hr(c3::HR_CMD_SEQ);
  msg = device_error_of([&] { table->run_rate(TableAxis::Inner, dps_to_radps(150), deg_to_rad(1000)); });
  EXPECT_NE(msg.find("inner axis: requested rate 150.000 °/s exceeds the table's rate limit of 100.000 °/s"), std::string::npos) << msg;
  EXPECT_EQ(raw().hr(c3::HR_CMD_SEQ), seq1);
  EXPECT_NEAR(radps_to_dps(table->rate_limit_radps(TableAxis::Inner)), 100.0, 1e-4);
  // The refused command left the running axis as it was.
  EXPECT_NEAR(radps_to_dps(emu->axis_truth(0).rate_radps), 400.0, 0.01);
  table->stop_all();
}

TEST_F(ModbusTurntableDriver, DroppedLinkIsLatchedAsLinkLostAndCommandsRefused) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  table->prepare(TableAxis::Inner);
  table->run_rate(TableAxis::Inner, dps_to_radps(60), deg_to_rad(500));
  wait_status([](const TurntableStatus& st) { return st.axis(TableAxis::Inner).at_rate; });

  emu->inject(TableFault::DropConnections);
  ASSERT_TRUE(wait_for([&] { return table->link_state() == LinkState::LinkLost; }, 5000ms));

  const std::string lost = device_error_of([&] { table->status(); });
  EXPECT_NE(lost.find(table->name() + ": link lost after 3 failed polls ("), std::string::npos) << lost;
  EXPECT_NE(lost.find("reconnect()"), std::string::npos) << lost;
  EXPECT_NE(device_error_of([&] { table->run_rate(TableAxis::Inner, dps_to_radps(10), deg_to_rad(100)); }).find("link lost"), std::string::npos);
  EXPECT_NE(device_error_of([&] { table->move_to(TableAxis::Inner, 0.0, dps_to_radps(10), deg_to_rad(100)); }).find("link lost"), std::string::npos);
  EXPECT_NE(device_error_of([&] { table->prepare(TableAxis::Inner); }).find("link lost"), std::string::npos);

  // The table side owns safety: a dropped connection while moving brakes every axis.
  ASSERT_TRUE(wait_for([&] { return truth_at_rest(); }));

  // LinkLost is latched although the table is reachable again.
  RawClient outside(emu->port());
  EXPECT_EQ(outside.ir(c3::IR_MAP_VERSION), c3::kMapVersion);
  EXPECT_TRUE(outside.ir(c3::IR_GLOBAL_STATUS) & c3::WatchdogTripped);
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(table->link_state(), LinkState::LinkLost);
  EXPECT_THROW(table->status(), DeviceError);

  // reconnect(): connected again; the latched watchdog fault is reported and must be reset.
  table->reconnect();
  EXPECT_EQ(table->link_state(), LinkState::Connected);
  TurntableStatus s = table->status();
  EXPECT_TRUE(s.watchdog_tripped);
  EXPECT_EQ(s.state, TableState::Fault);
  const std::string wd = device_error_of([&] { table->run_rate(TableAxis::Inner, dps_to_radps(10), deg_to_rad(100)); });
  EXPECT_NE(wd.find("watchdog fault latched"), std::string::npos) << wd;
  table->prepare(TableAxis::Inner);
  table->run_rate(TableAxis::Inner, dps_to_radps(10), deg_to_rad(100));
  s = wait_status([](const TurntableStatus& st) { return st.axis(TableAxis::Inner).at_rate; });
  EXPECT_FALSE(s.watchdog_tripped);
  table->stop_all();
}

TEST_F(ModbusTurntableDriver, StalledRepliesNeedThreeFailedPollsForLinkLost) {
  constexpr int kTimeoutMs = 200;
  ASSERT_NO_FATAL_FAILURE(start({}, driver_config(kTimeoutMs)));
  table->connect();
  wait_status([](const TurntableStatus& st) { return st.cycle_count > 0; });

  const auto t0 = std::chrono::steady_clock::now();
  emu->inject(TableFault::StallReplies);
  ASSERT_TRUE(wait_for([&] { return table->link_state() == LinkState::LinkLost; }, 5000ms));
  // Each failed poll waits out the response timeout: one or two failures are not enough.
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(3 * kTimeoutMs - 50));
  const std::string lost = device_error_of([&] { table->status(); });
  EXPECT_NE(lost.find("link lost after 3 failed polls"), std::string::npos) << lost;

  emu->clear(TableFault::StallReplies);
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(table->link_state(), LinkState::LinkLost) << "the driver never resumes on its own";
  table->reconnect();
  EXPECT_EQ(table->link_state(), LinkState::Connected);
  EXPECT_NO_THROW(table->status());
}

TEST_F(ModbusTurntableDriver, ExceptionRepliesCountAsFailedPolls) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  wait_status([](const TurntableStatus& st) { return st.cycle_count > 0; });
  emu->inject(TableFault::ModbusException);
  ASSERT_TRUE(wait_for([&] { return table->link_state() == LinkState::LinkLost; }, 5000ms));
  // The reason names what the table answered.
  const std::string lost = device_error_of([&] { table->status(); });
  EXPECT_NE(lost.find(std::string("link lost after 3 failed polls (") + modbus_strerror(EMBXSFAIL) + ")"), std::string::npos) << lost;
  emu->clear(TableFault::ModbusException);
  EXPECT_NE(device_error_of([&] { table->prepare(TableAxis::Inner); }).find("link lost"), std::string::npos);
  table->reconnect();
  EXPECT_EQ(table->link_state(), LinkState::Connected);
  table->prepare(TableAxis::Inner);
  wait_status([](const TurntableStatus& st) { return st.interlock_closed && st.axis(TableAxis::Inner).enabled; });
}

TEST_F(ModbusTurntableDriver, ReconnectSendsStopFirst) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  emu->inject(TableFault::DropConnections);  // the table is at rest: no watchdog trip
  ASSERT_TRUE(wait_for([&] { return table->link_state() == LinkState::LinkLost; }, 5000ms));

  // While the driver is out, an outside tool sets the inner axis turning.
  new_raw();
  raw().write(c3::HR_WATCHDOG_MS, 60000);
  ASSERT_NO_FATAL_FAILURE(raw().prepare(1));
  ASSERT_EQ(raw().go_rate(1, 120.0f), c3::Ok);
  ASSERT_TRUE(wait_for([&] { return raw().ir(c3::axis_base(1) + c3::IR_AXIS_STATUS) & c3::AtRate; }));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(table->link_state(), LinkState::LinkLost);
  EXPECT_NEAR(radps_to_dps(emu->axis_truth(0).rate_radps), 120.0, 0.01) << "a lost driver must not act on its own";
  const std::uint16_t ack_before = raw().ir(c3::IR_CMD_ACK_SEQ);

  table->reconnect();
  EXPECT_EQ(table->link_state(), LinkState::Connected);
  // One command, STOP, acknowledged OK; the table brakes to rest without a watchdog trip.
  EXPECT_EQ(raw().ir(c3::IR_CMD_ACK_SEQ), static_cast<std::uint16_t>(ack_before + 1));
  EXPECT_EQ(raw().ir(c3::IR_CMD_RESULT), c3::Ok);
  ASSERT_TRUE(wait_for([&] { return truth_at_rest(); }));
  const TurntableStatus s = wait_status(at_rest);
  EXPECT_FALSE(s.watchdog_tripped);
  EXPECT_FALSE(raw().ir(c3::IR_GLOBAL_STATUS) & c3::WatchdogTripped);
  EXPECT_TRUE(s.axis(TableAxis::Inner).enabled);
  EXPECT_EQ(raw().hr(c3::HR_WATCHDOG_MS), 500) << "the driver's watchdog setting is restored after STOP";
  // And the driver is fully usable again.
  table->run_rate(TableAxis::Inner, dps_to_radps(30), deg_to_rad(300));
  wait_status([](const TurntableStatus& st) { return st.axis(TableAxis::Inner).at_rate; });
  table->stop_all();
}

TEST_F(ModbusTurntableDriver, TableSafeGuardStopsTableWhenExceptionLeavesScope) {
  ASSERT_NO_FATAL_FAILURE(start());
  table->connect();
  table->prepare(TableAxis::Outer);
  table->prepare(TableAxis::Inner);
  bool was_at_rate = false, caught = false;
  try {
    TableSafeGuard guard(*table);
    table->run_rate(TableAxis::Outer, dps_to_radps(150), deg_to_rad(300));
    table->run_rate(TableAxis::Inner, dps_to_radps(-200), deg_to_rad(1000));
    was_at_rate = wait_for([&] {
      const TurntableStatus st = table->status();
      return st.axis(TableAxis::Outer).at_rate && st.axis(TableAxis::Inner).at_rate;
    });
    // The step's next command is refused: the DeviceError leaves the scope.
    table->run_rate(TableAxis::Outer, dps_to_radps(500), deg_to_rad(300));
  } catch (const DeviceError&) {
    caught = true;
  }
  ASSERT_TRUE(was_at_rate);
  ASSERT_TRUE(caught);
  ASSERT_TRUE(wait_for([&] { return truth_at_rest(); }));
  const TurntableStatus s = wait_status(at_rest);
  EXPECT_FALSE(s.watchdog_tripped) << "the guard's STOP stopped the table, not the watchdog";
  EXPECT_EQ(table->link_state(), LinkState::Connected);

  // Any exception type, on a second run.
  caught = false;
  try {
    TableSafeGuard guard(*table);
    table->run_rate(TableAxis::Outer, dps_to_radps(45), deg_to_rad(300));
    ASSERT_TRUE(wait_for([&] { return emu->axis_truth(2).rate_radps > dps_to_radps(40); }));
    throw std::runtime_error("procedure step failed");
  } catch (const std::runtime_error&) {
    caught = true;
  }
  ASSERT_TRUE(caught);
  ASSERT_TRUE(wait_for([&] { return truth_at_rest(); }));
  EXPECT_FALSE(table->status().watchdog_tripped);
}

TEST_F(ModbusTurntableDriver, TableSafeGuardStopsTableEvenAfterLinkLost) {
  ASSERT_NO_FATAL_FAILURE(start({}, driver_config(300)));
  table->connect();
  table->prepare(TableAxis::Inner);
  raw().write(c3::HR_WATCHDOG_MS, 60000);  // only the guard can stop the table in this test
  std::string error;
  try {
    TableSafeGuard guard(*table);
    table->run_rate(TableAxis::Inner, dps_to_radps(80), deg_to_rad(500));
    ASSERT_TRUE(wait_for([&] { return table->status().axis(TableAxis::Inner).at_rate; }));
    emu->inject(TableFault::StallReplies);
    ASSERT_TRUE(wait_for([&] { return table->link_state() == LinkState::LinkLost; }, 5000ms));
    emu->clear(TableFault::StallReplies);
    EXPECT_NEAR(radps_to_dps(emu->axis_truth(0).rate_radps), 80.0, 0.01);
    table->status();  // throws: the link is lost
  } catch (const DeviceError& e) {
    error = e.what();
  }
  EXPECT_NE(error.find("link lost"), std::string::npos) << error;
  ASSERT_TRUE(wait_for([&] { return truth_at_rest(); }));
  EXPECT_FALSE(raw().ir(c3::IR_GLOBAL_STATUS) & c3::WatchdogTripped) << "the guard's best-effort STOP stopped the table";
  EXPECT_EQ(table->link_state(), LinkState::LinkLost) << "stop_all does not resume the link";
}

}  // namespace

// ───────────── every table fault while turning: at rest within 1 s of detection ─────────────
//
// A procedure step turns the table under a TableSafeGuard and polls the driver;
// when the driver reports the fault (link lost, e-stop, watchdog) the step throws
// and the guard stops the table. Where no STOP can get through (exception or
// corrupt replies, stalled or dropped link) the table's own watchdog stops it.
// Either way every axis must be at rest within one second (wall clock) of the
// step seeing the fault, and the step's error must name the turntable and the fault.

enum class Injected { Drop, Stall, Exception, Corrupt, SoftEStop, HardwareEStop, WatchdogExpiry };

struct FaultCase {
  Injected fault;
  const char* name;
  const char* message_part;  ///< what the step's error must say
};

class TurntableFaultWhileTurning : public ModbusTurntableDriver, public ::testing::WithParamInterface<FaultCase> {};

TEST_P(TurntableFaultWhileTurning, StepFailsNamingTheFaultAndTheTableRestsWithinOneSecond) {
  const FaultCase fc = GetParam();
  // A short response timeout so that stalled replies are detected in ~1 s.
  ASSERT_NO_FATAL_FAILURE(start({}, driver_config(fc.fault == Injected::Stall ? 300 : 1000)));
  table->connect();
  table->prepare(TableAxis::Inner);
  table->prepare(TableAxis::Outer);

  std::string step_error;
  std::chrono::steady_clock::time_point detected{};
  try {
    TableSafeGuard guard(*table);
    table->run_rate(TableAxis::Inner, dps_to_radps(100), deg_to_rad(1000));
    table->run_rate(TableAxis::Outer, dps_to_radps(-60), deg_to_rad(300));
    wait_status([](const TurntableStatus& st) { return st.axis(TableAxis::Inner).at_rate && st.axis(TableAxis::Outer).at_rate; });
    ASSERT_FALSE(emu->at_rest_since().has_value());

    switch (fc.fault) {
      case Injected::Drop: emu->inject(TableFault::DropConnections); break;
      case Injected::Stall: emu->inject(TableFault::StallReplies); break;
      case Injected::Exception: emu->inject(TableFault::ModbusException); break;
      case Injected::Corrupt: emu->inject(TableFault::CorruptReplies); break;
      case Injected::SoftEStop: emu->inject(TableFault::SoftEStop); break;
      case Injected::HardwareEStop: emu->inject(TableFault::HardwareEStop); break;
      case Injected::WatchdogExpiry: emu->inject(TableFault::WatchdogExpiry); break;
    }
    // The step's loop: what a procedure does between samples.
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (std::chrono::steady_clock::now() < deadline) {
      const TurntableStatus s = table->status();  // throws DeviceError once the link is lost
      if (s.estop) throw DeviceError(table->name(), "e-stop is active");
      if (s.watchdog_tripped) throw DeviceError(table->name(), "the table's watchdog tripped");
      std::this_thread::sleep_for(2ms);
    }
    FAIL() << "the driver never reported the fault";
  } catch (const DeviceError& e) {
    detected = std::chrono::steady_clock::now();
    step_error = e.what();
  }
  EXPECT_EQ(step_error.rfind(table->name(), 0), 0u) << step_error;  // the device first
  EXPECT_NE(step_error.find(fc.message_part), std::string::npos) << step_error;

  ASSERT_TRUE(wait_for([&] { return emu->at_rest_since().has_value(); }, 5000ms)) << "the table never came to rest";
  const auto rest = *emu->at_rest_since();
  const double after_detection_s = std::chrono::duration<double>(rest - detected).count();
  EXPECT_LE(after_detection_s, 1.0) << "the table came to rest " << after_detection_s << " s after the step saw the fault";
  EXPECT_TRUE(truth_at_rest());
  RecordProperty("rest_after_detection_s", std::to_string(after_detection_s));
  emu->clear(TableFault::StallReplies);
  emu->clear(TableFault::ModbusException);
  emu->clear(TableFault::CorruptReplies);
}

INSTANTIATE_TEST_SUITE_P(
    EveryFault, TurntableFaultWhileTurning,
    ::testing::Values(FaultCase{Injected::Drop, "DroppedConnection", "link lost"},
                      FaultCase{Injected::Stall, "StalledReplies", "link lost"},
                      FaultCase{Injected::Exception, "ModbusException", "link lost"},
                      FaultCase{Injected::Corrupt, "CorruptReplies", "link lost"},
                      FaultCase{Injected::SoftEStop, "SoftEStop", "e-stop"},
                      FaultCase{Injected::HardwareEStop, "HardwareEStop", "e-stop"},
                      FaultCase{Injected::WatchdogExpiry, "WatchdogExpiry", "watchdog"}),
    [](const ::testing::TestParamInfo<FaultCase>& i) { return std::string(i.param.name); });
