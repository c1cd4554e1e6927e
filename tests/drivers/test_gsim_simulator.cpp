// GsimSimulator (the GSIM/1 driver) against the GSIM/1 emulator: the truth
// record through the protocol, state and PPS events, refusals and faults as
// DeviceError naming the simulator, SimulatorSafeGuard.
#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <thread>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/trajectory.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/emulators/gsim_emulator.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "navcal/drivers/gsim_simulator.hpp"

using namespace navcal;
using namespace navcal::drivers;
using namespace navcal::drivers::emulators;

namespace {

// Appendix C's example segments (accelerate 100 s +10 m/s; roll 20 s 45°;
// heading 30 s 90°; pitch 40 s 60°) shortened, then back level: 150 s.
const char* kScenario = R"({
  "start": {"gps_week": 2310, "gps_tow_s": 100000.25},
  "initial": {"lat_deg": 30.5, "lon_deg": 114.3, "height_m": 20.0, "speed_mps": 2.0,
              "roll_deg": 0.0, "pitch_deg": 0.0, "heading_deg": 0.0},
  "segments": [
    {"type": "accelerate", "duration_s": 50.0, "change": 10.0},
    {"type": "roll", "duration_s": 20.0, "change": 45.0},
    {"type": "heading", "duration_s": 30.0, "change": 90.0},
    {"type": "roll", "duration_s": 10.0, "change": -45.0},
    {"type": "pitch", "duration_s": 20.0, "change": 30.0},
    {"type": "pitch", "duration_s": 20.0, "change": -30.0}
  ]})";

// One hour at constant speed: long enough to be interrupted.
const char* kLongScenario = R"({
  "start": {"gps_week": 2310, "gps_tow_s": 5000},
  "initial": {"lat_deg": 30.5, "lon_deg": 114.3, "height_m": 20.0, "speed_mps": 10.0},
  "segments": [{"type": "accelerate", "duration_s": 3600.0, "change": 0.0}]})";

struct Bench {
  /// `feed`: what the in-process terminal would be handed (set before the start).
  explicit Bench(double speed = 500.0, SimulatorFeed feed = {}) {
    clock = std::make_shared<VirtualClock>(speed, 0);
    GsimEmulatorConfig c;
    c.imu_port = -1;
    emu = std::make_unique<GsimEmulator>(c, clock);
    emu->set_feed(std::move(feed));
    emu->start();
  }
  GsimSimulatorConfig driver_config(std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) const {
    GsimSimulatorConfig d;
    d.port = emu->port();
    d.request_timeout = timeout;
    return d;
  }
  std::shared_ptr<VirtualClock> clock;
  std::unique_ptr<GsimEmulator> emu;
};

bool contains(const std::string& s, const std::string& needle) { return s.find(needle) != std::string::npos; }

template <class F>
std::string device_error_of(F&& f) {
  try {
    f();
  } catch (const DeviceError& e) {
    return e.what();
  }
  return "(no DeviceError)";
}

template <class Pred>
bool eventually(Pred&& p) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    if (p()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

}  // namespace

TEST(GsimSimulator, TruthArrivesOnceInOrderAt200HzEqualToTheGeneratorWithStateAndPpsEvents) {
  Bench b(500.0);
  GsimSimulator s(b.driver_config());
  EXPECT_EQ(s.name(), "simulator " + b.emu->endpoint());
  s.connect();
  EXPECT_TRUE(contains(s.identify(), "GSIM"));
  EXPECT_EQ(s.status().state, SimState::None);
  s.load(kScenario);
  s.arm();
  s.run();

  std::vector<core::NavEpoch> truth;
  std::vector<SimState> states;
  std::vector<core::GpsTimeNs> pps;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  bool ended = false;
  while (!ended && std::chrono::steady_clock::now() < deadline) {
    while (auto e = s.next_truth(std::chrono::milliseconds(0))) truth.push_back(*e);
    if (auto ev = s.next_event(std::chrono::milliseconds(50))) {
      if (ev->kind == SimEvent::Kind::State) {
        states.push_back(ev->state);
        ended = ev->state == SimState::Ended;
      } else {
        pps.push_back(ev->t);
      }
    }
  }
  ASSERT_TRUE(ended);
  // The Ended event follows the last truth epoch on the same connection.
  while (auto e = s.next_truth(std::chrono::milliseconds(0))) truth.push_back(*e);
  while (auto ev = s.next_event(std::chrono::milliseconds(0)))
    if (ev->kind == SimEvent::Kind::Pps) pps.push_back(ev->t);

  const std::vector<SimState> expected{SimState::Loading, SimState::Ready, SimState::Arming, SimState::Armed, SimState::Running,
                                       SimState::Ended};
  EXPECT_EQ(states, expected);

  const core::Scenario sc = formats::scenario_from_json(kScenario, "test");
  const auto ref = core::generate_truth(sc, 200.0);
  ASSERT_EQ(truth.size(), ref.size());
  for (std::size_t i = 0; i < ref.size(); ++i) {
    const core::NavEpoch r = core::to_nav_epoch(ref[i]);
    ASSERT_EQ(truth[i].t, r.t) << i;
    // Shortest round-trip decimal: the same doubles.
    ASSERT_DOUBLE_EQ(truth[i].lat_rad, r.lat_rad) << i;
    ASSERT_DOUBLE_EQ(truth[i].lon_rad, r.lon_rad) << i;
    ASSERT_DOUBLE_EQ(truth[i].height_m, r.height_m) << i;
    for (int k = 0; k < 3; ++k) ASSERT_DOUBLE_EQ(truth[i].v_enu_mps[k], r.v_enu_mps[k]) << i;
    ASSERT_DOUBLE_EQ(truth[i].heading_rad, r.heading_rad) << i;
    ASSERT_DOUBLE_EQ(truth[i].pitch_rad, r.pitch_rad) << i;
    ASSERT_DOUBLE_EQ(truth[i].roll_rad, r.roll_rad) << i;
    if (i > 0) {
      ASSERT_EQ(truth[i].t - truth[i - 1].t, 5'000'000) << i;  // 200 Hz
    }
  }
  // PPS: every whole GPS second inside the scenario (it starts at .25 s), once, in order.
  ASSERT_EQ(pps.size(), 150u);
  for (std::size_t i = 0; i < pps.size(); ++i) {
    EXPECT_EQ(pps[i] % core::kNsPerSecond, 0);
    EXPECT_EQ(pps[i], sc.start + 750'000'000 + static_cast<core::GpsTimeNs>(i) * core::kNsPerSecond);
  }
  const SimStatus st = s.status();
  EXPECT_EQ(st.state, SimState::Ended);
  EXPECT_EQ(st.sim_time, ref.back().t);
  EXPECT_EQ(s.time(), ref.back().t);
  const SimCounters c = s.counters();
  EXPECT_EQ(c.truth_received, ref.size());
  EXPECT_EQ(c.truth_dropped + c.events_dropped + c.garbage_lines, 0u);
}

TEST(GsimSimulator, RefusalsAreDeviceErrorsNamingTheSimulatorAndTheProblem) {
  Bench b;
  GsimSimulator s(b.driver_config());
  s.connect();
  const std::string who = "simulator " + b.emu->endpoint() + ": ";
  std::string e = device_error_of([&] { s.run(); });
  EXPECT_TRUE(contains(e, who + "RUN refused: RUN needs state armed, simulator is none")) << e;
  std::string bad = kScenario;
  bad.replace(bad.find("\"change\": 30.0"), 14, "\"change\": 95.0");
  e = device_error_of([&] { s.load(bad); });
  EXPECT_TRUE(contains(e, who + "LOAD refused")) << e;
  EXPECT_TRUE(contains(e, "segment 4 (pitch)")) << e;
  e = device_error_of([&] { s.load("{not json"); });
  EXPECT_TRUE(contains(e, "not a JSON object")) << e;
  SimImuConfig imu;
  imu.rate_hz = 1000;
  imu.baud = 115200;
  e = device_error_of([&] { s.configure_imu(imu); });
  EXPECT_TRUE(contains(e, "115200 baud carries at most")) << e;
  imu = SimImuConfig{};
  imu.C_b_s(2, 2) = -1.0;
  e = device_error_of([&] { s.configure_imu(imu); });
  EXPECT_TRUE(contains(e, "not a rotation")) << e;
  e = device_error_of([&] { s.set_signal("Z77", false); });
  EXPECT_TRUE(contains(e, "not a satellite id")) << e;
  // A full, good configuration is accepted, and the error model arrives intact.
  imu = SimImuConfig{};
  imu.model.gyro.bias_radps = Eigen::Vector3d(1e-6, -2e-6, 3e-6);
  imu.model.gyro.misalignment_rad(1, 0) = 1e-4;
  imu.model.accel.scale_factor_error = Eigen::Vector3d(1e-4, 0, -2e-4);
  imu.model.gyro_noise.bias_instability_sigma = 1e-7;
  imu.model.gyro_noise.bias_instability_tau_s = 100.0;
  imu.seed = 77;
  s.configure_imu(imu);
  const SimImuConfig got = b.emu->imu_config();
  EXPECT_EQ(got.seed, 77u);
  EXPECT_NEAR(got.model.gyro.bias_radps.y(), -2e-6, 1e-18);
  EXPECT_NEAR(got.model.gyro.misalignment_rad(1, 0), 1e-4, 1e-16);
  EXPECT_NEAR(got.model.accel.scale_factor_error.z(), -2e-4, 1e-16);
  EXPECT_NEAR(got.model.gyro_noise.bias_instability_tau_s, 100.0, 1e-12);
  // Still connected and answering.
  EXPECT_EQ(s.status().state, SimState::None);
}

TEST(GsimSimulator, ADroppedConnectionFailsEveryCallNamingTheSimulator) {
  Bench b(100.0);
  GsimSimulator s(b.driver_config());
  s.connect();
  s.load(kLongScenario);
  s.arm();
  s.run();
  ASSERT_TRUE(s.next_truth(std::chrono::seconds(30)).has_value());
  b.emu->inject(SimFault::DropConnections);
  // Drains what arrived, then throws.
  const std::string e = device_error_of([&] {
    for (;;) s.next_truth(std::chrono::seconds(30));
  });
  EXPECT_TRUE(contains(e, "simulator " + b.emu->endpoint() + ": link lost")) << e;
  const std::string e2 = device_error_of([&] { s.status(); });
  EXPECT_TRUE(contains(e2, "simulator " + b.emu->endpoint())) << e2;
  EXPECT_TRUE(contains(e2, "STATUS not sent")) << e2;
  s.stop();  // never throws, even now
  // Reconnect: the simulator kept running; stop it.
  s.connect();
  EXPECT_EQ(s.status().state, SimState::Running);
  s.stop();
  EXPECT_EQ(b.emu->status().state, SimState::Ended);
}

TEST(GsimSimulator, StalledRepliesTimeOutAndGarbageLinesAreCountedAndSkipped) {
  Bench b;
  GsimSimulator s(b.driver_config(std::chrono::milliseconds(300)));
  s.connect();
  b.emu->inject(SimFault::StallReplies);
  const std::string e = device_error_of([&] { s.identify(); });
  EXPECT_TRUE(contains(e, "simulator " + b.emu->endpoint() + ": no reply to IDN within 0.3 s")) << e;
  b.emu->clear(SimFault::StallReplies);
  EXPECT_TRUE(contains(s.identify(), "GSIM"));

  b.emu->inject(SimFault::CorruptFrames);
  for (int i = 0; i < 40; ++i) EXPECT_EQ(s.status().state, SimState::None);
  s.load(kScenario);
  b.emu->clear(SimFault::CorruptFrames);
  const SimCounters c = s.counters();
  EXPECT_GT(c.garbage_lines, 0u);
  EXPECT_EQ(s.status().state, SimState::Ready);
}

TEST(GsimSimulator, AnEarlyEndProducesTheEndedStateEvent) {
  Bench b(100.0);
  GsimSimulator s(b.driver_config());
  s.connect();
  s.load(kLongScenario);
  s.arm();
  s.run();
  ASSERT_TRUE(s.next_truth(std::chrono::seconds(30)).has_value());
  b.emu->inject(SimFault::EndEarly);
  bool ended = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!ended && std::chrono::steady_clock::now() < deadline) {
    while (s.next_truth(std::chrono::milliseconds(0))) {
    }
    const auto ev = s.next_event(std::chrono::milliseconds(100));
    ended = ev && ev->kind == SimEvent::Kind::State && ev->state == SimState::Ended;
  }
  ASSERT_TRUE(ended);
  const SimStatus st = s.status();
  EXPECT_EQ(st.state, SimState::Ended);
  EXPECT_LT(core::seconds_between(st.scenario_start, st.sim_time), 3600.0);
  EXPECT_LT(s.counters().truth_received, 3600u * 200u);
}

TEST(GsimSimulator, SafeGuardStopsTheScenarioAndSwitchesTheRfOffWhenAnExceptionLeavesScope) {
  Bench b(100.0);
  GsimSimulator s(b.driver_config());
  s.connect();
  try {
    SimulatorSafeGuard guard(s);
    s.load(kLongScenario);
    s.arm();
    s.run();
    ASSERT_TRUE(s.next_truth(std::chrono::seconds(30)).has_value());
    EXPECT_EQ(b.emu->status().state, SimState::Running);
    throw std::runtime_error("a procedure step failed");
  } catch (const std::runtime_error&) {
  }
  const SimStatus st = b.emu->status();
  EXPECT_EQ(st.state, SimState::Ended);
  EXPECT_FALSE(st.gps_on || st.bds_on || st.glonass_on || st.galileo_on);
  EXPECT_EQ(st.satellites, 0);
  // The guard also works with nothing running, and on a lost link (no throw).
  { SimulatorSafeGuard idle(s); }
  b.emu->inject(SimFault::DropConnections);
  ASSERT_TRUE(eventually([&] {
    try {
      s.status();
      return false;
    } catch (const DeviceError&) {
      return true;
    }
  }));
  { SimulatorSafeGuard lost(s); }
}

// Guards the early-end fault as a procedure step meets it: the step records the
// truth under a SimulatorSafeGuard and fails, naming the simulator and how far
// the scenario got, when the simulator ends before the scenario's duration;
// every truth epoch sent before the end was delivered, once, in order (none
// lost), and the guard leaves the scenario stopped and the RF off.
TEST(GsimSimulator, AScenarioEndedEarlyFailsTheStepNamingTheSimulatorAndKeepsTheTruth) {
  Bench b(100.0);
  GsimSimulator s(b.driver_config());
  s.connect();
  std::vector<core::NavEpoch> truth;
  std::string step_error;
  try {
    SimulatorSafeGuard guard(s);
    s.load(kLongScenario);
    s.arm();
    s.run();
    const SimStatus st = s.status();
    const core::GpsTimeNs end = st.scenario_start + static_cast<core::GpsTimeNs>(st.scenario_duration_s * 1e9);
    bool injected = false;
    for (;;) {
      while (auto e = s.next_truth(std::chrono::milliseconds(0))) truth.push_back(*e);
      if (!injected && truth.size() > 2000) {
        b.emu->inject(SimFault::EndEarly);
        injected = true;
      }
      const auto ev = s.next_event(std::chrono::milliseconds(50));
      if (ev && ev->kind == SimEvent::Kind::State && ev->state == SimState::Ended) {
        // Events and truth come over one connection in order: what was sent before
        // the end is already queued.
        while (auto e = s.next_truth(std::chrono::milliseconds(0))) truth.push_back(*e);
        if (truth.empty() || truth.back().t < end)
          throw DeviceError(s.name(), "the scenario ended early, at " +
                                          std::to_string(core::seconds_between(st.scenario_start, ev->t)) + " s of " +
                                          std::to_string(st.scenario_duration_s) + " s");
        break;
      }
    }
  } catch (const DeviceError& e) {
    step_error = e.what();
  }
  EXPECT_EQ(step_error.rfind(s.name(), 0), 0u) << step_error;
  EXPECT_NE(step_error.find("ended early"), std::string::npos) << step_error;
  ASSERT_GT(truth.size(), 2000u);
  for (std::size_t i = 1; i < truth.size(); ++i) ASSERT_EQ(truth[i].t - truth[i - 1].t, 5'000'000) << "epoch " << i;
  EXPECT_EQ(s.counters().truth_received, truth.size());
  EXPECT_EQ(s.counters().truth_dropped, 0u);
  const SimStatus after = s.status();
  EXPECT_EQ(after.state, SimState::Ended);
  EXPECT_FALSE(after.gps_on || after.bds_on || after.glonass_on || after.galileo_on) << "the guard switched the RF off";
}

// The fixes the simulator's receiver hands the terminal come through the
// protocol as well: every one the in-process feed saw, the same doubles, with
// their solution, satellites and PDOP, at the GNSS rate, and none while the
// signal is off.
TEST(GsimSimulator, ReceiverFixesArriveAsTheFeedHandedThemAndStopDuringAnOutage) {
  std::mutex mu;
  std::vector<GnssObservation> fed;
  SimulatorFeed feed;
  feed.gnss = [&](const GnssObservation& o) {
    std::lock_guard lk(mu);
    fed.push_back(o);
  };
  Bench b(100.0, feed);  // 1.5 s of wall time: room to cut and restore on time
  GsimSimulator s(b.driver_config());
  s.connect();
  s.load(kScenario);
  SimGnssConfig g;
  g.rate_hz = 10.0;
  g.grade = SimGnssGrade::Rtk;
  g.seed = 7;
  s.configure_gnss(g);
  s.arm();
  s.run();
  std::vector<core::NavEpoch> got;
  const core::GpsTimeNs t0 = s.status().scenario_start;
  bool cut = false, restored = false;
  core::GpsTimeNs cut_at = 0, restored_at = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  bool ended = false;
  while (!ended && std::chrono::steady_clock::now() < deadline) {
    while (auto e = s.next_gnss(std::chrono::milliseconds(0))) got.push_back(*e);
    while (s.next_truth(std::chrono::milliseconds(0))) {
    }
    if (!cut && !got.empty() && got.back().t > t0 + 40 * core::kNsPerSecond) {
      s.set_signal("ALL", false);
      cut_at = s.time();
      cut = true;
    } else if (cut && !restored && s.time() > cut_at + 20 * core::kNsPerSecond) {
      restored_at = s.time();  // read before the signal returns: no fix may fall between the two
      s.set_signal("ALL", true);
      restored = true;
    }
    if (auto ev = s.next_event(std::chrono::milliseconds(5)))
      ended = ev->kind == SimEvent::Kind::State && ev->state == SimState::Ended;
  }
  ASSERT_TRUE(ended);
  while (auto e = s.next_gnss(std::chrono::milliseconds(0))) got.push_back(*e);
  ASSERT_TRUE(cut && restored);

  std::lock_guard lk(mu);
  ASSERT_EQ(got.size(), fed.size()) << "every fix fed to the terminal is on the wire";
  ASSERT_GT(got.size(), 1000u) << "first " << (got.empty() ? 0 : got.front().t - t0) << " ns, last "
                               << (got.empty() ? 0 : got.back().t - t0) << " ns, cut " << cut_at - t0 << ", restored " << restored_at - t0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].t, fed[i].fix.t) << i;
    ASSERT_EQ(got[i].lat_rad, fed[i].fix.lat_rad) << i;
    ASSERT_EQ(got[i].lon_rad, fed[i].fix.lon_rad) << i;
    ASSERT_EQ(got[i].height_m, fed[i].fix.height_m) << i;
    for (int k = 0; k < 3; ++k) ASSERT_EQ(got[i].v_enu_mps[k], fed[i].fix.v_enu_mps[k]) << i;
    ASSERT_EQ(got[i].solution, core::NavSolution::RtkFixed) << i;
    ASSERT_EQ(got[i].satellites, fed[i].satellites) << i;
    ASSERT_GE(got[i].satellites, 4) << i;
    ASSERT_EQ(got[i].pdop, fed[i].pdop) << i;
    EXPECT_FALSE(got[i].has_attitude());
    EXPECT_FALSE(got[i].t > cut_at && got[i].t < restored_at) << "a fix at " << got[i].t << " inside the outage";
  }
  // 10 Hz outside the outage: 150 s of scenario less the ≈ 20 s cut.
  std::size_t gaps = 0;
  for (std::size_t i = 1; i < got.size(); ++i)
    if (got[i].t - got[i - 1].t != 100'000'000) ++gaps;
  EXPECT_EQ(gaps, 1u) << "one gap: the outage";
  const SimCounters cn = s.counters();
  EXPECT_EQ(cn.gnss_received, got.size());
  EXPECT_EQ(cn.gnss_dropped + cn.garbage_lines, 0u);
}

// A timed SIGNAL takes effect exactly at its scenario time, however far the
// reader lags: the last fix is the one before it, and a time already
// produced, or a timed change with no scenario armed, is refused by name.
TEST(GsimSimulator, ATimedCutTakesEffectExactlyAtItsScenarioTime) {
  Bench b(2000.0);
  GsimSimulator s(b.driver_config());
  s.connect();
  EXPECT_NE(device_error_of([&] { s.set_signal("ALL", false, 1); }).find("needs state armed or running"), std::string::npos);
  s.load(kScenario);
  SimGnssConfig g;
  g.rate_hz = 10.0;
  s.configure_gnss(g);
  s.arm();
  const core::GpsTimeNs t0 = s.status().scenario_start;
  const core::GpsTimeNs cut = t0 + 60'050'000'000;  // between two fixes
  s.set_signal("ALL", false, cut);
  EXPECT_NE(device_error_of([&] { s.set_signal("ALL", true, t0 - 1); }).find("after the scenario time produced so far"), std::string::npos);
  s.run();
  std::vector<core::NavEpoch> fixes;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  bool ended = false;
  while (!ended && std::chrono::steady_clock::now() < deadline) {
    while (auto f = s.next_gnss(std::chrono::milliseconds(0))) fixes.push_back(*f);
    while (s.next_truth(std::chrono::milliseconds(0))) {
    }
    if (auto ev = s.next_event(std::chrono::milliseconds(5)))
      ended = ev->kind == SimEvent::Kind::State && ev->state == SimState::Ended;
  }
  ASSERT_TRUE(ended);
  while (auto f = s.next_gnss(std::chrono::milliseconds(0))) fixes.push_back(*f);
  ASSERT_FALSE(fixes.empty());
  EXPECT_EQ(fixes.back().t, t0 + 60'000'000'000) << "the last fix is the one before the cut, and none after it";
  EXPECT_EQ(fixes.size(), 601u) << "0 … 60 s at 10 Hz";
  EXPECT_FALSE(s.status().gps_on) << "the cut stays in effect";
}
