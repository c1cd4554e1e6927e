// End to end over loopback: VirtualTerminal (server) → TcpTerminalLink (client).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "navcal/core/earth.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"

using namespace navcal;
using namespace std::chrono_literals;
using drivers::DeviceError;
using drivers::TcpTerminalLink;
using drivers::TcpTerminalLinkConfig;
using drivers::emulators::PlateMotion;
using drivers::emulators::VirtualTerminal;
using drivers::emulators::VirtualTerminalConfig;

namespace {

constexpr double kLatDeg = 39.98;
constexpr double kRateDps = 10.0;
constexpr std::int64_t kPeriodNs = 10'000'000;  // 100 Hz
// GPS week 2300, TOW 1234.5678 s: deliberately not on a sample epoch.
constexpr core::GpsTimeNs kStart = 2300LL * 604800 * 1'000'000'000LL + 1'234'567'800'000LL;

VirtualTerminalConfig noiseless_config() {
  VirtualTerminalConfig c;
  c.output_rate_hz = 100.0;
  c.latitude_rad = core::deg_to_rad(kLatDeg);
  c.height_m = 50.0;
  c.seed = 7;
  c.imu.gyro.scale_factor_error = {150e-6, -80e-6, 60e-6};
  c.imu.gyro.bias_radps = {core::dph_to_radps(5.0), core::dph_to_radps(-3.0), core::dph_to_radps(2.0)};
  c.imu.gyro.misalignment_rad(1, 0) = core::arcsec_to_rad(20.0);  // L_yx: X rotation seen by gyro y
  c.imu.gyro.misalignment_rad(2, 0) = core::arcsec_to_rad(-15.0); // L_zx
  c.imu.gyro.arw_radpsqrts = 0.0;
  return c;
}

Eigen::Matrix3d Rz(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return R;
}

// A level plate turning at a constant rate about its vertical axis, fed to the
// terminal the way the turntable emulator's physics thread would.
struct Plate {
  core::GpsTimeNs t = kStart;
  double rate_radps = core::dps_to_radps(kRateDps);
  std::int64_t step_ns = 1'000'000;

  double azimuth_at(core::GpsTimeNs when) const { return rate_radps * static_cast<double>(when - kStart) * 1e-9; }

  void run(VirtualTerminal& vt, double seconds) {
    const auto steps = std::llround(seconds * 1e9 / static_cast<double>(step_ns));
    for (long long i = 0; i < steps; ++i) {
      t += step_ns;
      PlateMotion m;
      m.t = t;
      m.dt_s = static_cast<double>(step_ns) * 1e-9;
      m.C_plate_n = Rz(azimuth_at(t));
      m.omega_np_p_radps = {0.0, 0.0, rate_radps};
      vt.on_plate_motion(m);
    }
  }
};

struct Loopback : ::testing::Test {
  VirtualTerminalConfig cfg = noiseless_config();
  std::unique_ptr<VirtualTerminal> vt;
  std::unique_ptr<TcpTerminalLink> link;
  Plate plate;
  core::ImuSample last;  ///< the last sample read in warm_up()

  void start(std::size_t queue_capacity = 1'000'000) {
    vt = std::make_unique<VirtualTerminal>(cfg);
    vt->start();
    TcpTerminalLinkConfig lc;
    lc.port = vt->port();
    lc.queue_capacity = queue_capacity;
    link = std::make_unique<TcpTerminalLink>(lc);
    link->open();
  }

  // The server accepts the connection asynchronously: feed motion until the
  // first sample arrives, so that every later sample is known to be sent.
  void warm_up() {
    for (int i = 0; i < 200; ++i) {
      plate.run(*vt, 0.01);
      if (auto s = link->next_imu(50ms)) {
        last = *s;
        return;
      }
    }
    FAIL() << "no sample arrived from the virtual terminal";
  }

  // Reads until the stream pauses; checks the time tags follow `last` 10 ms apart.
  std::vector<core::ImuSample> read_chain(std::chrono::milliseconds pause = 300ms) {
    std::vector<core::ImuSample> got;
    while (auto s = link->next_imu(pause)) {
      EXPECT_EQ(s->device_time_ns - last.device_time_ns, kPeriodNs) << "after sample " << got.size();
      EXPECT_EQ(s->device_time_ns % kPeriodNs, 0) << "epochs are whole multiples of the period";
      last = *s;
      got.push_back(*s);
    }
    return got;
  }

  core::GpsTimeNs last_epoch_fed() const { return plate.t / kPeriodNs * kPeriodNs; }
};

double K(const VirtualTerminalConfig& c, int i) { return 1.0 + c.imu.gyro.scale_factor_error[i]; }

// Expected output for the "+x up" mounting, derived from the geometry rather
// than from C_b_plate: body X is up, body Y lies along the plate's x axis
// (cosψ, sinψ, 0) in ENU and body Z along its y axis (−sinψ, cosψ, 0).
Eigen::Vector3d expected_gyro_dps_plus_x(const VirtualTerminalConfig& c, double psi) {
  const double W = core::kEarthRate_radps, phi = c.latitude_rad;
  const Eigen::Vector3d w(core::dps_to_radps(kRateDps) + W * std::sin(phi), W * std::cos(phi) * std::sin(psi),
                          W * std::cos(phi) * std::cos(psi));
  Eigen::Matrix3d L = c.imu.gyro.misalignment_rad;
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    double in = w[i] + c.imu.gyro.bias_radps[i];
    for (int j = 0; j < 3; ++j)
      if (j != i) in += L(i, j) * w[j];
    out[i] = core::radps_to_dps(K(c, i) * in);
  }
  return out;
}

}  // namespace

TEST_F(Loopback, SamplesArriveInOrderWithTheTrueRateThroughTheErrorModel) {
  cfg.temperature_c = 38.5;
  start();
  vt->set_mounting(core::AxisUp::PlusX);
  warm_up();
  plate.run(*vt, 2.0);
  const auto got = read_chain();
  ASSERT_EQ(got.size(), 200u);
  EXPECT_EQ(last.device_time_ns, last_epoch_fed()) << "the newest full interval was sent";

  const double W_dps = core::radps_to_dps(core::kEarthRate_radps);
  const double expected_x = K(cfg, 0) * (kRateDps + W_dps * std::sin(cfg.latitude_rad) + core::radps_to_dph(cfg.imu.gyro.bias_radps[0]) / 3600.0);
  const double g = core::normal_gravity_mps2(cfg.latitude_rad, cfg.height_m);
  double sum_x = 0;
  for (const auto& s : got) {
    const Eigen::Vector3d out = core::rad_to_deg(1.0) * s.gyro_radps;
    sum_x += out.x();
    // The sample is the mean over (t − 10 ms, t]: the plate's azimuth at mid-interval.
    const Eigen::Vector3d e = expected_gyro_dps_plus_x(cfg, plate.azimuth_at(s.device_time_ns - kPeriodNs / 2));
    EXPECT_NEAR(out.x(), e.x(), 5.1e-5);
    EXPECT_NEAR(out.y(), e.y(), 5.1e-5);
    EXPECT_NEAR(out.z(), e.z(), 5.1e-5);
    // Body X up on a level plate: f_b = (g, 0, 0), to the 1e-4 g output resolution.
    EXPECT_NEAR(s.accel_mps2.norm(), g, 1e-3);
    EXPECT_NEAR(s.accel_mps2.x(), g, 5.1e-4);
    EXPECT_NEAR(s.accel_mps2.y(), 0.0, 5.1e-4);
    EXPECT_DOUBLE_EQ(s.temperature_c, 38.5);
    EXPECT_GT(s.host_steady_ns, 0);
    EXPECT_GT(s.host_system_ns, 0);
  }
  // K_x·(10 °/s + ω_ie·sinφ + B_x) to the output resolution.
  EXPECT_NEAR(sum_x / static_cast<double>(got.size()), expected_x, 1e-4);

  const auto c = link->counters();
  EXPECT_EQ(c.lines_rejected, 0u);
  EXPECT_GE(c.lines_ok, 201u);
  EXPECT_GE(vt->sentences_sent(), c.lines_ok);
}

// Guards the splitting of a physics step across a sample epoch: 3 ms steps
// never line up with 10 ms samples, and each sample must still be the exact
// mean over its own interval.
TEST_F(Loopback, PhysicsStepsThatStraddleEpochs) {
  start();
  vt->set_mounting(core::AxisUp::PlusX);
  plate.step_ns = 3'000'000;
  warm_up();
  plate.run(*vt, 0.999);
  const auto got = read_chain();
  ASSERT_EQ(got.size(), 100u);
  EXPECT_EQ(last.device_time_ns, last_epoch_fed());
  for (const auto& s : got) {
    const Eigen::Vector3d e = expected_gyro_dps_plus_x(cfg, plate.azimuth_at(s.device_time_ns - kPeriodNs / 2));
    EXPECT_NEAR(core::radps_to_dps(s.gyro_radps.x()), e.x(), 5.1e-5);
  }
}

TEST_F(Loopback, GarbageIsRejectedWhileGoodSamplesKeepArriving) {
  start();
  warm_up();
  const auto before = link->counters();
  vt->set_garbage(true);
  plate.run(*vt, 1.0);
  const auto got = read_chain();
  EXPECT_EQ(got.size(), 100u) << "garbage between sentences must not cost a good sentence";
  const auto after = link->counters();
  EXPECT_GT(after.lines_rejected, before.lines_rejected + 10);
  EXPECT_GT(after.checksum_errors, 0u);
  EXPECT_GT(after.malformed, 0u);
  EXPECT_GT(after.unknown_sentences, 0u);
  EXPECT_EQ(after.lines_rejected, after.checksum_errors + after.malformed + after.overlong + after.unknown_sentences);

  vt->set_garbage(false);
  const auto quiet = link->counters();
  plate.run(*vt, 0.2);
  EXPECT_EQ(read_chain().size(), 20u);
  EXPECT_EQ(link->counters().lines_rejected, quiet.lines_rejected);
}

TEST_F(Loopback, ServerCloseDrainsTheQueueThenThrows) {
  start();
  warm_up();
  plate.run(*vt, 0.5);
  std::this_thread::sleep_for(50ms);
  vt->stop();
  std::size_t n = 0;
  try {
    for (;;) {
      auto s = link->next_imu(2s);
      ASSERT_TRUE(s) << "the link neither delivered nor reported the end";
      EXPECT_EQ(s->device_time_ns - last.device_time_ns, kPeriodNs);
      last = *s;
      ++n;
    }
  } catch (const DeviceError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("terminal 127.0.0.1:" + std::to_string(vt->port())), std::string::npos) << what;
    EXPECT_NE(what.find("connection closed by the terminal"), std::string::npos) << what;
    EXPECT_EQ(e.device(), link->name());
  }
  EXPECT_EQ(n, 50u) << "every sample sent before the close is delivered first";
  // And it stays ended.
  EXPECT_THROW(link->next_imu(10ms), DeviceError);
}

TEST_F(Loopback, FullQueueDropsTheOldestAndCountsThem) {
  start(10);
  warm_up();
  const auto t0 = last.device_time_ns;
  const auto ok0 = link->counters().lines_ok;
  plate.run(*vt, 0.5);
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (link->counters().lines_ok < ok0 + 50 && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(5ms);
  const auto c = link->counters();
  ASSERT_EQ(c.lines_ok, ok0 + 50);
  EXPECT_EQ(c.dropped_queue_full, 40u);
  auto s = link->next_imu(100ms);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->device_time_ns, t0 + 41 * kPeriodNs) << "the newest ten are kept";
  link->discard_pending();
  EXPECT_FALSE(link->next_imu(20ms));
}

TEST_F(Loopback, SilentTerminalSendsNothingUntilCleared) {
  start();
  warm_up();
  const auto t0 = last.device_time_ns;
  vt->set_silent(true);
  plate.run(*vt, 0.3);
  EXPECT_FALSE(link->next_imu(100ms));
  vt->set_silent(false);
  plate.run(*vt, 0.1);
  auto s = link->next_imu(1s);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->device_time_ns, t0 + 31 * kPeriodNs);
}

TEST_F(Loopback, RemountingDoesNotMixTwoMountings) {
  start();
  vt->set_mounting(core::AxisUp::PlusX);
  warm_up();
  plate.run(*vt, 0.105);  // end part-way through a sample interval
  const core::GpsTimeNs t_change = plate.t;
  ASSERT_NE(t_change % kPeriodNs, 0) << "the test needs a change inside an interval";
  vt->set_mounting(core::AxisUp::PlusZ);
  EXPECT_EQ(vt->mounting(), core::AxisUp::PlusZ);
  plate.run(*vt, 0.2);

  const double g = core::normal_gravity_mps2(cfg.latitude_rad, cfg.height_m);
  std::vector<core::ImuSample> got;
  while (auto s = link->next_imu(300ms)) got.push_back(*s);
  ASSERT_FALSE(got.empty());
  bool seen_after = false;
  core::GpsTimeNs prev = last.device_time_ns;
  for (const auto& s : got) {
    const core::GpsTimeNs E = s.device_time_ns;
    ASSERT_FALSE(E - kPeriodNs < t_change && t_change < E) << "a sample spans the re-mounting";
    if (E <= t_change) {
      EXPECT_NEAR(core::radps_to_dps(s.gyro_radps.x()), kRateDps, 0.01);
      EXPECT_NEAR(s.accel_mps2.x(), g, 1e-3);
      EXPECT_EQ(E - prev, kPeriodNs);
    } else {
      if (!seen_after) {
        // The first sample after the change is the next full interval.
        EXPECT_EQ(E, (t_change / kPeriodNs + 2) * kPeriodNs);
        seen_after = true;
      } else {
        EXPECT_EQ(E - prev, kPeriodNs);
      }
      EXPECT_NEAR(core::radps_to_dps(s.gyro_radps.z()), kRateDps, 0.01);
      EXPECT_NEAR(core::radps_to_dps(s.gyro_radps.x()), 0.0, 0.01);
      EXPECT_NEAR(s.accel_mps2.z(), g, 1e-3);
    }
    prev = E;
  }
  EXPECT_TRUE(seen_after);
}

TEST_F(Loopback, SeveralClientsReceiveTheSameStream) {
  start();
  TcpTerminalLinkConfig lc;
  lc.port = vt->port();
  TcpTerminalLink second(lc);
  second.open();
  // Warm up until both links hear the terminal.
  core::ImuSample last2;
  bool first_ok = false, second_ok = false;
  for (int i = 0; i < 200 && !(first_ok && second_ok); ++i) {
    plate.run(*vt, 0.01);
    while (auto s = link->next_imu(first_ok ? 0ms : 20ms)) last = *s, first_ok = true;
    while (auto s = second.next_imu(second_ok ? 0ms : 20ms)) last2 = *s, second_ok = true;
  }
  ASSERT_TRUE(first_ok && second_ok);
  plate.run(*vt, 0.3);
  const auto a = read_chain();
  std::vector<core::ImuSample> b;
  while (auto s = second.next_imu(300ms)) b.push_back(*s);
  ASSERT_EQ(a.size(), 30u);
  ASSERT_GE(b.size(), 30u);
  const std::vector<core::ImuSample> tail(b.end() - 30, b.end());
  for (std::size_t i = 0; i < 30; ++i) {
    EXPECT_EQ(tail[i].device_time_ns, a[i].device_time_ns);
    EXPECT_EQ(tail[i].gyro_radps, a[i].gyro_radps);
  }
}

// Guards the terminal's write path against clients that hang up while a write is
// in flight (a job's link closing between axes): the terminal keeps serving, and
// the client that stays connected loses nothing. (Run under the asan preset, a
// freed write buffer shows up here.)
TEST_F(Loopback, ClientsHangingUpMidStreamLeaveTheOthersWhole) {
  start();
  warm_up();
  TcpTerminalLinkConfig lc;
  lc.port = vt->port();
  std::vector<core::ImuSample> got;
  for (int round = 0; round < 60; ++round) {
    TcpTerminalLink passer(lc);
    passer.open();
    plate.run(*vt, 0.05);
    (void)passer.next_imu(round % 2 ? 5ms : 0ms);
    passer.close();  // while the terminal is writing to it
    while (auto s = link->next_imu(0ms)) {
      EXPECT_EQ(s->device_time_ns - last.device_time_ns, kPeriodNs);
      last = *s;
      got.push_back(*s);
    }
  }
  plate.run(*vt, 0.1);
  const auto tail = read_chain();
  EXPECT_EQ(last.device_time_ns, last_epoch_fed());
  EXPECT_GE(got.size() + tail.size(), 60u * 5u);
}

TEST(TcpTerminalLink, RefusedConnectionNamesTheTerminal) {
  int port = 0;
  {
    VirtualTerminal vt(VirtualTerminalConfig{});
    vt.start();
    port = vt.port();
    vt.stop();
  }
  TcpTerminalLinkConfig lc;
  lc.port = port;
  TcpTerminalLink link(lc);
  EXPECT_EQ(link.name(), "terminal 127.0.0.1:" + std::to_string(port));
  try {
    link.open();
    FAIL() << "connected to a closed port";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("terminal 127.0.0.1:" + std::to_string(port) + ": cannot connect ("), std::string::npos) << e.what();
  }
  EXPECT_THROW(link.next_imu(1ms), DeviceError);
  link.close();
  link.close();  // idempotent
}

TEST(TcpTerminalLink, CloseIsQuickAndIdempotentAndReopenWorks) {
  VirtualTerminal vt(VirtualTerminalConfig{});
  vt.start();
  TcpTerminalLinkConfig lc;
  lc.port = vt.port();
  TcpTerminalLink link(lc);
  link.open();
  const auto t0 = std::chrono::steady_clock::now();
  link.close();
  link.close();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  try {
    link.next_imu(10ms);
    FAIL() << "a closed link returned";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("closed"), std::string::npos) << e.what();
  }
  link.open();
  EXPECT_FALSE(link.next_imu(10ms));
}

TEST(VirtualTerminal, RejectsAnImpossibleConfig) {
  VirtualTerminalConfig c;
  c.output_rate_hz = 0.0;
  EXPECT_THROW(VirtualTerminal{c}, std::invalid_argument);
  c.output_rate_hz = 100.0;
  c.imu.gyro.arw_radpsqrts = -1.0;
  EXPECT_THROW(VirtualTerminal{c}, std::invalid_argument);
}

namespace {

/// The gyro x output, by time tag, of a terminal with `seed` (and a noisy gyro)
/// on `plate` for about a quarter of a second, as a client receives it.
std::map<core::GpsTimeNs, double> noisy_gyro_x(std::uint64_t seed, Plate plate) {
  VirtualTerminalConfig c;
  c.seed = seed;
  c.imu.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(0.5);
  VirtualTerminal vt(c);
  vt.start();
  TcpTerminalLinkConfig lc;
  lc.port = vt.port();
  TcpTerminalLink link(lc);
  link.open();
  std::map<core::GpsTimeNs, double> xs;
  for (int i = 0; i < 200 && xs.empty(); ++i) {
    plate.run(vt, 0.01);
    if (auto s = link.next_imu(50ms)) xs[s->device_time_ns] = s->gyro_radps.x();
  }
  plate.run(vt, 0.2);
  while (auto s = link.next_imu(300ms)) xs[s->device_time_ns] = s->gyro_radps.x();
  return xs;
}

}  // namespace

// Guards determinism: the same seed and motion give the same noisy output at
// the same epochs (the noise sequence follows the epochs, not the clients).
TEST(VirtualTerminal, NoiseIsSeeded) {
  const auto run = [](std::uint64_t seed) { return noisy_gyro_x(seed, Plate{}); };
  const auto a = run(11), b = run(11), c = run(12);
  std::size_t common = 0, differ = 0;
  for (const auto& [t, x] : a) {
    if (auto it = b.find(t); it != b.end()) {
      EXPECT_EQ(x, it->second);
      ++common;
    }
    if (auto it = c.find(t); it != c.end() && it->second != x) ++differ;
  }
  EXPECT_GE(common, 20u);
  EXPECT_GE(differ, 15u);
}

// Guards against a restarted terminal repeating the noise of its last run: the
// same seed powered on at another second draws other noise, so a job resumed
// after a restart does not record the same noise twice (which the Type A of a
// multi-position evaluation does not allow for). At rest, so the truth of the
// n-th sample is the same in both runs and only the noise can differ.
TEST(VirtualTerminal, APowerOnAtAnotherSecondDrawsOtherNoise) {
  const auto run = [](core::GpsTimeNs start) {
    Plate plate;
    plate.t = start;
    plate.rate_radps = 0;
    std::vector<double> xs;  // in order: the n-th sample of each run has the same truth
    for (const auto& [t, x] : noisy_gyro_x(11, plate)) xs.push_back(x);
    return xs;
  };
  const auto a = run(kStart), again = run(kStart), later = run(kStart + 10 * core::kNsPerSecond);
  const std::size_t n = std::min({a.size(), again.size(), later.size()});
  ASSERT_GE(n, 20u);
  std::size_t same_again = 0, same_later = 0;
  for (std::size_t i = 0; i < n; ++i) {
    same_again += a[i] == again[i];
    same_later += a[i] == later[i];
  }
  EXPECT_EQ(same_again, n) << "the same seed and start give the same noise";
  EXPECT_LE(same_later, 1u) << "a power-on 10 s later repeats the noise of the first";
}
