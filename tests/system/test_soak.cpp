// Soak tests: a terminal streaming for one simulated hour at high virtual speed,
// through the real wire protocols on loopback and navcal's real drivers, all in
// this process (so every queue and buffer of the terminal, the emulators and
// the link is in the memory measured here).
//   1. $GTIMU at 2 kHz: a VirtualTerminal on a RestingPlate, read by
//      TcpTerminalLink::next_imu — 7 200 000 samples, each once, in order.
//   2. $GPFPD at 200 Hz: the terminal navigating on the GsimEmulator's IMU and
//      GNSS (scenario loaded and run through the GsimSimulator driver), read by
//      TcpTerminalLink::next_nav — 720 000 epochs, each once, in order, 5 ms apart.
// Both sample this process's VmRSS at every 10 % of the hour and require no
// growth after a warm-up. Wall time and rate are printed, never asserted.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/time.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/emulators/gsim_emulator.hpp"
#include "navcal/drivers/emulators/resting_plate.hpp"
#include "navcal/drivers/emulators/virtual_clock.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "navcal/drivers/gsim_simulator.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"

using namespace navcal;
using namespace std::chrono_literals;
namespace emu = navcal::drivers::emulators;

namespace {

// Virtual seconds per real second. One simulated hour in about a minute in an
// optimised build (60×), in a few minutes in a Debug build (the navigation
// filter and the parsers are several times slower unoptimised). Both leave the
// consumer well ahead of the terminal's 8 MB slow-client limit. Selected by
// An unoptimised build needs some 27 (GTIMU) and 12 (GPFPD) minutes for the hour
// here: the tests skip themselves there, saying so; CI builds optimised.
// __OPTIMIZE__, not NDEBUG: the "ci" preset builds -O2 -g with assertions on.
#if defined(__OPTIMIZE__)
constexpr bool kOptimised = true;
constexpr double kGtimuSpeed = 60.0;
constexpr double kGpfpdSpeed = 60.0;
#else
constexpr double kGtimuSpeed = 25.0;
constexpr double kGpfpdSpeed = 20.0;
constexpr bool kOptimised = false;
#endif

constexpr std::int64_t kHour_ns = 3600 * core::kNsPerSecond;
// A bound on RSS growth after the warm-up. The process's legitimately varying
// buffers are bounded: the terminal's outbox (8 MB cap) and per-client backlog
// (8 MB cap) are normally a few kB, the link's queues hold what the consumer has
// not yet taken (here at most some thousand samples of ~100 B). A leak of only
// 3 bytes per sample over the 80 % of the hour after the warm-up (5.76 M $GTIMU
// samples) exceeds 16 MB; for $GPFPD (576 000 epochs, each also carrying a truth
// line, an IMU increment and GNSS work) 30 bytes per epoch does.
constexpr long kRssGrowthBound_kB = 16 * 1024;

/// This process's resident set size [kB], from /proc/self/status (VmRSS).
long rss_kb() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

/// RSS readings at every 10 % of the hour (index 0 = before the first sample).
struct RssLog {
  std::vector<long> kb;
  std::vector<std::uint64_t> consumer_lag;  ///< sentences sent but not yet taken from the link

  /// One reading; printed at once (progress of a long run).
  void take(const char* what, std::uint64_t lag, std::chrono::steady_clock::time_point t0) {
    kb.push_back(rss_kb());
    consumer_lag.push_back(lag);
    const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[%s] %3zu %% of the hour after %6.1f s: VmRSS %ld kB, consumer lag %llu\n", what, (kb.size() - 1) * 10, wall_s,
                kb.back(), static_cast<unsigned long long>(lag));
    std::fflush(stdout);
  }
  void print(const char* what) const {
    std::printf("[%s] VmRSS by fraction of the hour (kB; consumer lag in sentences):\n", what);
    for (std::size_t i = 0; i < kb.size(); ++i)
      std::printf("  %3zu %%  %8ld kB  lag %llu\n", i * 10, kb[i], static_cast<unsigned long long>(consumer_lag[i]));
  }
  /// After the warm-up (the 20 % reading) no reading may exceed it by more than the bound.
  void expect_no_growth(const char* what) const {
    ASSERT_EQ(kb.size(), 11u) << what;
    for (long v : kb) ASSERT_GT(v, 0) << what << ": VmRSS not readable from /proc/self/status";
    const long base = kb[2];
    const long peak = *std::max_element(kb.begin() + 2, kb.end());
    std::printf("[%s] RSS growth after the warm-up: %ld kB (bound %ld kB)\n", what, peak - base, kRssGrowthBound_kB);
    EXPECT_LE(peak - base, kRssGrowthBound_kB) << what << ": memory grew after the warm-up";
  }
};

void print_rate(const char* what, std::uint64_t n, std::chrono::steady_clock::time_point t0) {
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[%s] %llu sentences in %.1f s wall time: %.0f sentences/s\n", what, static_cast<unsigned long long>(n), wall_s,
              static_cast<double>(n) / wall_s);
}

drivers::TcpTerminalLinkConfig link_to(const emu::VirtualTerminal& t) {
  drivers::TcpTerminalLinkConfig c;
  c.host = "127.0.0.1";
  c.port = t.port();
  c.connect_timeout_ms = 5000;
  return c;
}

/// The terminal's client session is accepted on its io thread after connect()
/// returns: give it time before anything is sent, so that every sentence the
/// terminal counts reaches the link.
void let_the_terminal_accept() { std::this_thread::sleep_for(300ms); }

// ───────────────────────────── 1. $GTIMU at 2 kHz ─────────────────────────────

// The terminal's own IMU (E.json form): tactical-grade biases, scale factors,
// misalignments and white noise, seeded.
const char* const kGtimuTerminal = R"({
  "seed": 21, "output_format": "GTIMU", "output_rate_hz": 2000,
  "latitude_deg": 39.9, "longitude_deg": 116.3, "height_m": 50.0,
  "gyro":  {"scale_factor_ppm": [150, -80, 60], "bias_dph": [3.0, -2.0, 5.0],
            "misalignment_arcsec": {"yx": 20, "zx": -15, "xy": 10, "zy": 25, "xz": -30, "yz": 12},
            "arw_dpsh": 0.01},
  "accel": {"scale_factor_ppm": [300, -200, 150], "bias_mg": [0.8, -0.5, 1.2],
            "misalignment_arcsec": {"yx": 30, "zx": -20, "xy": 15, "zy": 40, "xz": -25, "yz": 10},
            "vrw_mpsh": 0.02}
})";

constexpr std::int64_t kGtimuPeriod_ns = 500'000;  // 2 kHz
constexpr std::uint64_t kGtimuSamples = kHour_ns / kGtimuPeriod_ns;  // 7 200 000

/// $GTIMU carries the time of week to 0.1 ms (formats::format_gtimu: three
/// decimals on whole milliseconds, a fourth between them), so every 2 kHz epoch
/// arrives exactly: a lost or repeated sample fails this check at once.
core::GpsTimeNs gtimu_wire_tag(core::GpsTimeNs t) { return t; }

/// Lets exactly one hour of the resting plate's motion through to the terminal:
/// from the first whole GPS second after the plate started to one hour later,
/// steps at either end cut at those instants (a resting plate's motion is the
/// same over any part of a step). The terminal's first full $GTIMU interval is
/// then (T0, T0 + 500 µs] and its last ends at T0 + 1 h.
class OneHourOfPlate {
 public:
  explicit OneHourOfPlate(emu::VirtualTerminal& t) : terminal_(t) {}
  void operator()(const emu::PlateMotion& m) {
    const core::GpsTimeNs step_ns = std::llround(m.dt_s * 1e9);
    core::GpsTimeNs a = m.t - step_ns, b = m.t;
    if (t0_.load() < 0) t0_ = (a / core::kNsPerSecond + 1) * core::kNsPerSecond;
    const core::GpsTimeNs t0 = t0_.load(), t1 = t0 + kHour_ns;
    a = std::max(a, t0);
    b = std::min(b, t1);
    if (b <= a) return;
    emu::PlateMotion g = m;
    g.t = b;
    g.dt_s = static_cast<double>(b - a) * 1e-9;
    terminal_.on_plate_motion(g);
  }
  /// T0, or −1 before the plate's first step.
  core::GpsTimeNs start() const { return t0_.load(); }

 private:
  emu::VirtualTerminal& terminal_;
  std::atomic<core::GpsTimeNs> t0_{-1};
};

// ───────────────────────────── 2. $GPFPD at 200 Hz ─────────────────────────────

// One hour of Appendix C segments, a land vehicle: cruise (static alignment is
// not possible, so the heading comes from the GNSS course during the first
// cruise), accelerations, turns, gentle climbs and descents, rolls into turns,
// long cruises. Durations sum to exactly 3600 s.
const char* const kHourScenario = R"({
  "start": {"gps_week": 2310, "gps_tow_s": 200000},
  "initial": {"lat_deg": 30.5, "lon_deg": 114.3, "height_m": 20.0, "speed_mps": 8.0,
              "roll_deg": 0.0, "pitch_deg": 0.0, "heading_deg": 45.0},
  "segments": [
    {"type": "accelerate", "duration_s": 60.0,  "change": 0.0},
    {"type": "accelerate", "duration_s": 40.0,  "change": 12.0},
    {"type": "accelerate", "duration_s": 200.0, "change": 0.0},
    {"type": "roll",       "duration_s": 5.0,   "change": 10.0},
    {"type": "heading",    "duration_s": 30.0,  "change": 90.0},
    {"type": "roll",       "duration_s": 5.0,   "change": -10.0},
    {"type": "accelerate", "duration_s": 300.0, "change": 0.0},
    {"type": "pitch",      "duration_s": 10.0,  "change": 3.0},
    {"type": "accelerate", "duration_s": 120.0, "change": 0.0},
    {"type": "pitch",      "duration_s": 10.0,  "change": -6.0},
    {"type": "accelerate", "duration_s": 120.0, "change": 0.0},
    {"type": "pitch",      "duration_s": 10.0,  "change": 3.0},
    {"type": "heading",    "duration_s": 60.0,  "change": -180.0},
    {"type": "accelerate", "duration_s": 400.0, "change": 0.0},
    {"type": "accelerate", "duration_s": 30.0,  "change": -10.0},
    {"type": "heading",    "duration_s": 40.0,  "change": 1.0, "turns": 1},
    {"type": "accelerate", "duration_s": 500.0, "change": 0.0},
    {"type": "accelerate", "duration_s": 30.0,  "change": 10.0},
    {"type": "heading",    "duration_s": 30.0,  "change": 45.0},
    {"type": "accelerate", "duration_s": 600.0, "change": 0.0},
    {"type": "heading",    "duration_s": 50.0,  "change": -100.0},
    {"type": "accelerate", "duration_s": 950.0, "change": 0.0}
  ]})";

// The simulated IMU (E.json form): a tactical-grade unit, as the terminal's
// filter expects (terminal_navigator.hpp tactical_imu_model).
const char* const kSimImuModel = R"({
  "gyro":  {"bias_dph": [0.8, -0.6, 1.0], "arw_dpsh": 0.05, "scale_factor_ppm": [50, -40, 30]},
  "accel": {"bias_mg": [0.2, -0.15, 0.25], "vrw_mpsh": 0.02, "scale_factor_ppm": [100, -80, 60]}
})";

constexpr std::int64_t kGpfpdPeriod_ns = 5'000'000;  // 200 Hz

// The first epoch sent, the last and how many: see GpfpdIsSentEveryFiveMillisecondsForOneHour.
constexpr std::uint64_t kGpfpdEpochs = kHour_ns / kGpfpdPeriod_ns;  // 720 000

/// Horizontal distance between two positions [m].
double horizontal_m(double lat1, double lon1, double lat2, double lon2) {
  const auto r = core::radii_of_curvature(lat2);
  return std::hypot((lat1 - lat2) * r.meridian_m, core::wrap_pi(lon1 - lon2) * r.prime_vertical_m * std::cos(lat2));
}

bool gnss_aided(core::NavSolution s) {
  return s == core::NavSolution::Single || s == core::NavSolution::Dgnss || s == core::NavSolution::RtkFloat ||
         s == core::NavSolution::RtkFixed;
}

}  // namespace

// Every $GTIMU sample of one simulated hour at 2 kHz, first to 7 200 000th,
// arrives once and in order (each on its 500 µs epoch, as the wire's 1 ms time
// resolution carries it), as many as the terminal sent, none rejected or
// dropped, and the process's memory does not grow.
TEST(Soak, GtimuAt2kHzForOneSimulatedHourArrivesOnceInOrderWithoutMemoryGrowth) {
  if (!kOptimised) GTEST_SKIP() << "the soak tests need an optimised build (the ci preset: bash deploy/navcal.sh test)";
  const core::GpsTimeNs clock_start = core::gps_time_from_week_tow(2300, 100000.0);
  auto clock = std::make_shared<emu::VirtualClock>(kGtimuSpeed, clock_start);
  emu::VirtualTerminal terminal(emu::virtual_terminal_config_from_json(kGtimuTerminal));
  terminal.start();
  drivers::TcpTerminalLink link(link_to(terminal));
  link.open();
  let_the_terminal_accept();

  OneHourOfPlate gate(terminal);
  // A resting plate's motion is the same in any step: 10 ms steps (20 samples
  // each) keep the per-step work of the physics thread small at high speed.
  emu::RestingPlateConfig pc;
  pc.step_s = 10e-3;
  emu::RestingPlate plate(pc, clock, [&gate](const emu::PlateMotion& m) { gate(m); });

  RssLog rss;
  const auto wall0 = std::chrono::steady_clock::now();
  rss.take("GTIMU 2 kHz", 0, wall0);
  plate.start();

  const double g = core::normal_gravity_mps2(core::deg_to_rad(39.9), 50.0);
  std::uint64_t n = 0, equal_tag_pairs = 0, identical_neighbours = 0, implausible = 0;
  core::GpsTimeNs t0 = -1, prev_tag = 0;
  std::optional<core::ImuSample> prev;
  std::string failure;
  try {
    while (n < kGtimuSamples) {
      const auto s = link.next_imu(10s);
      if (!s) {
        failure = "the terminal went silent after " + std::to_string(n) + " samples";
        break;
      }
      if (n == 0) t0 = gate.start();
      ++n;
      const core::GpsTimeNs expected = gtimu_wire_tag(t0 + static_cast<core::GpsTimeNs>(n) * kGtimuPeriod_ns);
      if (s->device_time_ns != expected) {
        failure = "sample " + std::to_string(n) + " has time tag " + std::to_string(s->device_time_ns) + " ns, expected " +
                  std::to_string(expected) + " ns (T0 + " + std::to_string(n) + " × 500 µs): " +
                  (s->device_time_ns < expected ? "a repeated sample" : "a lost sample");
        break;
      }
      if (n > 1 && s->device_time_ns == prev_tag) ++equal_tag_pairs;
      // A repeated sentence would also repeat all six noisy channels (σ per sample
      // ≈ 0.0075 °/s and 1.5 mg against 1e-4 °/s and 0.1 mg output resolution).
      if (prev && s->gyro_radps == prev->gyro_radps && s->accel_mps2 == prev->accel_mps2) ++identical_neighbours;
      // At rest, z up: the specific force is gravity and the rate the earth's, within
      // biases (1.2 mg, 5 °/h), scale factors and white noise (per sample 1σ ≈ 0.015 m/s²
      // and 0.0075 °/s at 2 kHz): 0.15 m/s² and 0.2 °/s are some ten σ and more.
      if (!(std::abs(s->accel_mps2.norm() - g) < 0.15 && s->gyro_radps.norm() < core::dps_to_radps(0.2))) ++implausible;
      prev_tag = s->device_time_ns;
      prev = s;
      if (n % (kGtimuSamples / 10) == 0) rss.take("GTIMU 2 kHz", terminal.sentences_sent() - n, wall0);
    }
  } catch (const drivers::DeviceError& e) {
    failure = std::string("after ") + std::to_string(n) + " samples: " + e.what();
  }
  print_rate("GTIMU 2 kHz", n, wall0);

  // The hour is over: nothing more comes, and the terminal sent exactly what arrived.
  std::optional<core::ImuSample> extra;
  if (failure.empty()) {
    try {
      extra = link.next_imu(1000ms);
    } catch (const drivers::DeviceError& e) {
      failure = std::string("after the hour: ") + e.what();
    }
  }
  plate.stop();
  const std::uint64_t sent = terminal.sentences_sent();
  const drivers::LinkCounters c = link.counters();
  link.close();
  terminal.stop();

  rss.print("GTIMU 2 kHz");
  std::printf("[GTIMU 2 kHz] sent %llu, received %llu, lines ok %llu, rejected %llu, dropped %llu; "
              "%llu consecutive pairs share a 1 ms wire tag\n",
              static_cast<unsigned long long>(sent), static_cast<unsigned long long>(n),
              static_cast<unsigned long long>(c.lines_ok), static_cast<unsigned long long>(c.lines_rejected),
              static_cast<unsigned long long>(c.dropped_queue_full), static_cast<unsigned long long>(equal_tag_pairs));

  ASSERT_TRUE(failure.empty()) << failure;
  EXPECT_EQ(n, kGtimuSamples);
  EXPECT_FALSE(extra.has_value()) << "a sample after the hour, time tag " << extra->device_time_ns;
  EXPECT_EQ(t0 % core::kNsPerSecond, 0);
  EXPECT_EQ(prev_tag, t0 + kHour_ns);  // the 7 200 000th sample ends the hour
  EXPECT_EQ(sent, kGtimuSamples);
  EXPECT_EQ(c.lines_ok, kGtimuSamples);
  EXPECT_EQ(c.nav_lines_ok, 0u);
  EXPECT_EQ(c.lines_rejected, 0u);
  EXPECT_EQ(c.dropped_queue_full, 0u);
  // Half-millisecond epochs round up onto the next one's millisecond: one pair in two.
  EXPECT_EQ(equal_tag_pairs, 0u);  // every sample its own tag
  EXPECT_EQ(identical_neighbours, 0u);
  EXPECT_EQ(implausible, 0u);
  rss.expect_no_growth("GTIMU 2 kHz");
}

// The terminal navigating for one simulated hour on the simulator's IMU and
// GNSS: every $GPFPD epoch arrives once, in order, 5 ms apart, as many as the
// hour holds on the output grid, none rejected or dropped, GNSS-aided after
// alignment and near the truth; memory does not grow.
//
// The count: the scenario runs from S = week 2310, TOW 200000 s for 3600 s. The
// simulator's IMU produces an increment per 5 ms interval, time-tagged at the
// interval's end (sync delay 0): S + 5 ms … S + 3600 s, 720 000 of them (the
// truth epoch at S has no interval). The terminal's output epochs are the whole
// multiples of 5 ms its navigation reaches; its first increment covers (S, S + 5 ms],
// so it sends at S + k·5 ms for k = 1 … 720 000: 3600 s / 5 ms epochs.
TEST(Soak, GpfpdAt200HzForOneSimulatedHourArrivesOnceInOrderWithoutMemoryGrowth) {
  if (!kOptimised) GTEST_SKIP() << "the soak tests need an optimised build (the ci preset: bash deploy/navcal.sh test)";
  const core::Scenario sc = drivers::formats::scenario_from_json(kHourScenario, "soak scenario");
  ASSERT_DOUBLE_EQ(core::scenario_duration_s(sc), 3600.0);
  const core::GpsTimeNs S = sc.start;

  emu::VirtualTerminalConfig tc;
  tc.output_format = emu::TerminalOutputFormat::Gpfpd;
  tc.output_rate_hz = 200.0;
  tc.imu_source = emu::TerminalImuSource::External;
  tc.latitude_rad = core::deg_to_rad(30.5);
  tc.longitude_rad = core::deg_to_rad(114.3);
  tc.height_m = 20.0;
  tc.seed = 31;
  emu::VirtualTerminal terminal(tc);
  terminal.start();
  drivers::TcpTerminalLink link(link_to(terminal));
  link.open();
  let_the_terminal_accept();

  auto clock = std::make_shared<emu::VirtualClock>(kGpfpdSpeed, 0);
  emu::GsimEmulatorConfig ec;
  ec.imu_port = -1;  // the IMU goes to the terminal in process (its external-IMU input)
  emu::GsimEmulator sim_emu(ec, clock);
  sim_emu.set_feed(terminal.feed());
  sim_emu.start();

  drivers::GsimSimulatorConfig dc;
  dc.port = sim_emu.port();
  dc.request_timeout = 10s;
  drivers::GsimSimulator sim(dc);
  drivers::SimulatorSafeGuard guard(sim);
  sim.connect();
  sim.load(kHourScenario);
  drivers::SimImuConfig ic;
  ic.rate_hz = 200.0;
  std::optional<std::uint64_t> unused_seed;
  ic.model = drivers::formats::imu_error_model_from_json(kSimImuModel, "soak IMU", unused_seed);
  ic.seed = 7;
  sim.configure_imu(ic);
  drivers::SimGnssConfig gc;
  gc.rate_hz = 10.0;
  gc.grade = drivers::SimGnssGrade::Dgnss;
  gc.seed = 8;
  sim.configure_gnss(gc);
  sim.arm();

  RssLog rss;
  const auto wall0 = std::chrono::steady_clock::now();
  rss.take("GPFPD 200 Hz", 0, wall0);
  sim.run();

  // Position checked against the truth record (through GSIM/1) once a second.
  std::map<core::GpsTimeNs, core::NavEpoch> nav_at_second, truth_at_second;
  std::uint64_t compared = 0, not_aided = 0, too_far = 0, truth_n = 0;
  double max_h_m = 0.0, max_v_m = 0.0;
  bool ended = false;
  const core::GpsTimeNs aligned_after = S + 60 * core::kNsPerSecond;  // alignment and convergence
  const auto drain_simulator = [&] {
    while (auto e = sim.next_truth(0ms)) {
      ++truth_n;
      if ((e->t - S) % core::kNsPerSecond == 0 && e->t > aligned_after) truth_at_second.emplace(e->t, *e);
    }
    while (auto ev = sim.next_event(0ms))
      if (ev->kind == drivers::SimEvent::Kind::State && ev->state == drivers::SimState::Ended) ended = true;
    for (auto it = nav_at_second.begin(); it != nav_at_second.end();) {
      const auto tr = truth_at_second.find(it->first);
      if (tr == truth_at_second.end()) {
        ++it;
        continue;
      }
      const core::NavEpoch& n = it->second;
      const double h = horizontal_m(n.lat_rad, n.lon_rad, tr->second.lat_rad, tr->second.lon_rad);
      const double v = std::abs(n.height_m - tr->second.height_m);
      max_h_m = std::max(max_h_m, h);
      max_v_m = std::max(max_v_m, v);
      if (!(h < 5.0 && v < 5.0)) ++too_far;  // DGNSS: 0.5 m / 0.8 m 1σ
      ++compared;
      truth_at_second.erase(tr);
      it = nav_at_second.erase(it);
    }
  };

  std::uint64_t n = 0;
  core::GpsTimeNs prev_t = 0;
  std::string failure;
  try {
    while (n < kGpfpdEpochs) {
      const auto e = link.next_nav(10s);
      if (!e) {
        failure = "the terminal went silent after " + std::to_string(n) + " epochs";
        break;
      }
      ++n;
      const core::GpsTimeNs expected = S + static_cast<core::GpsTimeNs>(n) * kGpfpdPeriod_ns;
      if (e->t != expected) {
        failure = "epoch " + std::to_string(n) + " has time tag " + std::to_string(e->t) + " ns, expected " +
                  std::to_string(expected) + " ns (S + " + std::to_string(n) + " × 5 ms): " +
                  (e->t < expected ? "a repeated epoch" : "a lost epoch");
        break;
      }
      prev_t = e->t;
      if (e->t > aligned_after) {
        if (!gnss_aided(e->solution)) ++not_aided;
        if (!(e->has_position() && e->has_velocity() && e->has_attitude())) ++not_aided;
        if ((e->t - S) % core::kNsPerSecond == 0) nav_at_second.emplace(e->t, *e);
      }
      if (n % 1000 == 0) drain_simulator();
      if (n % (kGpfpdEpochs / 10) == 0) rss.take("GPFPD 200 Hz", terminal.sentences_sent() - n, wall0);
    }
  } catch (const drivers::DeviceError& e) {
    failure = std::string("after ") + std::to_string(n) + " epochs: " + e.what();
  }
  print_rate("GPFPD 200 Hz", n, wall0);

  // The scenario ends with the last epoch: wait for the Ended event and the
  // last truth, then nothing more may come from the terminal.
  std::optional<core::NavEpoch> extra;
  if (failure.empty()) {
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    while (!ended && std::chrono::steady_clock::now() < deadline) {
      drain_simulator();
      std::this_thread::sleep_for(10ms);
    }
    drain_simulator();
    try {
      extra = link.next_nav(1000ms);
    } catch (const drivers::DeviceError& e) {
      failure = std::string("after the hour: ") + e.what();
    }
  }
  const std::uint64_t sent = terminal.sentences_sent();
  const drivers::LinkCounters c = link.counters();
  const drivers::SimCounters sc_counters = sim.counters();
  const emu::GsimEmulatorCounters ecount = sim_emu.counters();
  sim.stop();
  sim.close();
  sim_emu.stop();
  link.close();
  terminal.stop();

  rss.print("GPFPD 200 Hz");
  std::printf("[GPFPD 200 Hz] sent %llu, received %llu, lines ok %llu, rejected %llu, dropped %llu; truth %llu, "
              "imu %llu, fixes %llu; position vs truth at %llu seconds: max horizontal %.2f m, max vertical %.2f m\n",
              static_cast<unsigned long long>(sent), static_cast<unsigned long long>(n),
              static_cast<unsigned long long>(c.lines_ok), static_cast<unsigned long long>(c.lines_rejected),
              static_cast<unsigned long long>(c.dropped_queue_full), static_cast<unsigned long long>(truth_n),
              static_cast<unsigned long long>(ecount.imu_samples), static_cast<unsigned long long>(ecount.gnss_fixes),
              static_cast<unsigned long long>(compared), max_h_m, max_v_m);

  ASSERT_TRUE(failure.empty()) << failure;
  EXPECT_EQ(n, kGpfpdEpochs);
  EXPECT_TRUE(ended) << "no Ended state event within 60 s of the last epoch";
  EXPECT_FALSE(extra.has_value()) << "an epoch after the hour, time tag " << extra->t;
  EXPECT_EQ(prev_t, S + kHour_ns);  // the 720 000th epoch ends the hour
  EXPECT_EQ(sent, kGpfpdEpochs);
  EXPECT_EQ(c.lines_ok, kGpfpdEpochs);
  EXPECT_EQ(c.nav_lines_ok, kGpfpdEpochs);
  EXPECT_EQ(c.lines_rejected, 0u);
  EXPECT_EQ(c.dropped_queue_full, 0u);
  EXPECT_EQ(ecount.imu_samples, kGpfpdEpochs);
  EXPECT_EQ(ecount.slow_clients_dropped, 0u);
  EXPECT_EQ(truth_n, kGpfpdEpochs + 1);  // 200 Hz truth from S to S + 1 h inclusive
  EXPECT_EQ(sc_counters.truth_dropped + sc_counters.events_dropped + sc_counters.garbage_lines, 0u);
  EXPECT_EQ(not_aided, 0u) << "epochs after alignment that were not GNSS-aided or lacked position/velocity/attitude";
  EXPECT_EQ(compared, 3600u - 60u);  // every whole second after the first minute
  EXPECT_EQ(too_far, 0u);
  rss.expect_no_growth("GPFPD 200 Hz");
}
