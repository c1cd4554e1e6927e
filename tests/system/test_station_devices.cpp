// System test of the virtual station's devices, driven directly through navcal's
// drivers (no job engine): the CALTT-3 table through ModbusTurntable, the terminal's
// stream through TcpTerminalLink, the fixture that re-mounts the terminal. A
// four-position gyro bias test and a six-position accelerometer test are run at
// high virtual speed, the samples are written as a turntable raw record in the
// `navcal analyze imu` layout, the real `navcal` binary analyses it, and its
// results are checked against the error model the virtual terminal was given —
// the station's published validation truth — within their stated uncertainties.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "navcal/core/turntable_analysis.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/drivers/formats/turntable_record.hpp"
#include "navcal/drivers/modbus_turntable.hpp"
#include "navcal/drivers/emulators/terminal_navigator.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/gsim_simulator.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"
#include "navcal/drivers/terminal_control.hpp"

namespace fs = std::filesystem;
using namespace navcal;
using namespace std::chrono_literals;
using nlohmann::json;

namespace {

// The virtual terminal's error model, in the station's configuration format
// (E.json fields): what navcal must find.
const char* const kTerminalModel = R"({
  "seed": 11, "output_rate_hz": 200,
  "gyro":  {"scale_factor_ppm": [150, -80, 60], "bias_dph": [3.0, -2.0, 5.0],
            "misalignment_arcsec": {"yx": 20, "zx": -15, "xy": 10, "zy": 25, "xz": -30, "yz": 12},
            "arw_dpsh": 0.01},
  "accel": {"scale_factor_ppm": [300, -200, 150], "bias_mg": [0.8, -0.5, 1.2],
            "misalignment_arcsec": {"yx": 30, "zx": -20, "xy": 15, "zy": 40, "xz": -25, "yz": 10},
            "vrw_mpsh": 0.02}
})";

constexpr double kLatitude_deg = 39.9;
constexpr double kHeight_m = 50.0;
constexpr double kSpeed = 50.0;  // virtual seconds per real second

std::string run_capture(const std::string& cmd, int& status) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) {
    status = -1;
    return out;
  }
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  status = ::pclose(p);
  return out;
}

/// The virtual station and navcal's drivers for its table and terminal.
struct Bench {
  Bench() {
    drivers::emulators::VirtualStationConfig vc;
    vc.speed = kSpeed;
    vc.latitude_rad = core::deg_to_rad(kLatitude_deg);
    vc.height_m = kHeight_m;
    vc.terminal = drivers::emulators::virtual_terminal_config_from_json(kTerminalModel);
    vs = std::make_unique<drivers::emulators::VirtualStation>(vc);
    vs->start();
    drivers::ModbusTurntableConfig tc;
    const std::string ep = vs->turntable_endpoint();
    tc.host = ep.substr(0, ep.rfind(':'));
    tc.port = std::stoi(ep.substr(ep.rfind(':') + 1));
    tc.response_timeout_ms = 1000;
    table = std::make_unique<drivers::ModbusTurntable>(tc);
    drivers::TcpTerminalLinkConfig lc;
    const std::string tep = vs->terminal_endpoint();
    lc.host = tep.substr(0, tep.rfind(':'));
    lc.port = std::stoi(tep.substr(tep.rfind(':') + 1));
    link = std::make_unique<drivers::TcpTerminalLink>(lc);
  }
  ~Bench() {
    if (table) table->stop_all();
    link.reset();
    table.reset();
    vs->stop();
  }

  /// Inner axis to `theta_rad` (counter-clockwise), waits until in position.
  void position_inner(double theta_rad) {
    table->move_to(drivers::TableAxis::Inner, theta_rad, core::dps_to_radps(60), core::deg_to_rad(200));
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    for (;;) {
      const auto s = table->status();
      const auto& a = s.axis(drivers::TableAxis::Inner);
      if (a.in_position && !a.moving && std::abs(a.position_rad - theta_rad) < core::deg_to_rad(0.001)) return;
      if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("the inner axis did not reach its position");
      std::this_thread::sleep_for(5ms);
    }
  }

  /// One static dwell of `seconds` of the terminal's own time, appended to `rows`.
  /// It starts with the first sample tagged at or after the station's time now:
  /// samples still in flight (a loaded machine leaves some in the socket) were
  /// taken before the table reached its position or the terminal was re-mounted.
  void dwell(const std::string& step, core::TurntableTest test, core::AxisUp o, double heading_rad, double seconds,
             std::vector<core::TurntableRow>& rows) {
    link->discard_pending();
    const core::GpsTimeNs not_before = vs->clock().now();
    std::int64_t t_first = 0;
    std::size_t n = 0;
    for (;;) {
      const auto s = link->next_imu(5000ms);
      if (!s) throw std::runtime_error("the terminal went silent during " + step);
      if (s->device_time_ns < not_before) continue;
      if (n == 0) t_first = s->device_time_ns;
      if (static_cast<double>(s->device_time_ns - t_first) * 1e-9 >= seconds) break;
      if (!have_origin) {
        origin = s->device_time_ns;
        have_origin = true;
      }
      rows.push_back({static_cast<double>(s->device_time_ns - origin) * 1e-9, step, test, o, heading_rad, 0.0, s->gyro_radps,
                      s->accel_mps2});
      ++n;
    }
  }

  std::unique_ptr<drivers::emulators::VirtualStation> vs;
  std::unique_ptr<drivers::ModbusTurntable> table;
  std::unique_ptr<drivers::TcpTerminalLink> link;
  bool have_origin = false;
  std::int64_t origin = 0;
};

/// |measured − truth| / U for one JSON estimate {value, U, k}.
double normalised_error(const json& est, double truth) {
  const double U = est.at("U").get<double>();
  EXPECT_GT(U, 0.0);
  return std::abs(est.at("value").get<double>() - truth) / U;
}

}  // namespace

TEST(StationDevices, FourPositionGyroBiasAndSixPositionAccelerometerAgreeWithTheTruth) {
  Bench b;
  b.table->connect();
  b.table->prepare(drivers::TableAxis::Inner);
  b.link->open();
  std::vector<core::TurntableRow> rows;

  // Four-position (SPEC §7.2.3): +z up, table azimuth 0°, 90°, 180°, 270° (clockwise:
  // the inner axis turns the other way), 60 s each.
  b.vs->fixture().mount(core::AxisUp::PlusZ);
  for (int k = 0; k < 4; ++k) {
    const double heading = core::deg_to_rad(90.0 * k);
    b.position_inner(-heading);
    b.dwell("four-" + std::to_string(k), core::TurntableTest::FourPosition, core::AxisUp::PlusZ, heading, 60.0, rows);
  }
  // Six-position: each body axis up and down at azimuth 0, 30 s each.
  b.position_inner(0.0);
  for (const core::AxisUp o : {core::AxisUp::PlusX, core::AxisUp::MinusX, core::AxisUp::PlusY, core::AxisUp::MinusY,
                               core::AxisUp::PlusZ, core::AxisUp::MinusZ}) {
    b.vs->fixture().mount(o);
    b.dwell("six" + std::string(core::to_string(o)), core::TurntableTest::SixPosition, o, 0.0, 30.0, rows);
  }
  b.table->stop_all();
  ASSERT_GT(rows.size(), 4u * 60 * 200 * 99 / 100 + 6u * 30 * 200 * 99 / 100);

  // The raw record in the analyze-imu layout, analysed by the real binary.
  const fs::path dir = fs::temp_directory_path() / ("navcal-station-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path record = dir / "record.csv";
  {
    std::ofstream out(record);
    drivers::formats::write_turntable_record(out, rows);
  }
  int status = 0;
  const std::string out = run_capture(std::string(NAVCAL_BIN) + " analyze imu --input " + record.string() + " --latitude " +
                                          std::to_string(kLatitude_deg) + " --height " + std::to_string(kHeight_m) + " --json",
                                      status);
  fs::remove_all(dir);
  ASSERT_EQ(status, 0) << out;
  const json a = json::parse(out);

  const json truth = json::parse(kTerminalModel);
  std::vector<double> en;
  const char* axes[] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    // Gyro bias: the model's input-equivalent bias B.
    const double e = normalised_error(a["gyro"]["bias_dph"][axes[i]], truth["gyro"]["bias_dph"][i].get<double>());
    en.push_back(e);
    EXPECT_LE(e, 1.5) << "gyro bias " << axes[i] << ": " << a["gyro"]["bias_dph"][axes[i]].dump();
  }
  // Accelerometer: the model y = K·[(I + M)·f + B] is the specification's
  // y = b + S·f with b = K·B, S_ii = K_i, S_ij = K_i·M_ij.
  constexpr double mg = 1e-3 * core::kStandardGravity_mps2;
  const json& acc = a["accel"];
  ASSERT_EQ(acc["method"], "six_position") << acc.dump();
  double K[3];
  for (int i = 0; i < 3; ++i) {
    K[i] = 1.0 + truth["accel"]["scale_factor_ppm"][i].get<double>() * 1e-6;
    const double bias_truth = K[i] * truth["accel"]["bias_mg"][i].get<double>() * mg;
    const double e = normalised_error(acc["bias_mps2"][axes[i]], bias_truth);
    en.push_back(e);
    EXPECT_LE(e, 1.5) << "accel bias " << axes[i] << ": " << acc["bias_mps2"][axes[i]].dump() << " truth " << bias_truth;
    const json& sf = acc["scale_factor"][axes[i]];
    const double ek = std::abs(sf["K_error_ppm"].get<double>() - truth["accel"]["scale_factor_ppm"][i].get<double>()) / sf["U_ppm"].get<double>();
    en.push_back(ek);
    EXPECT_LE(ek, 1.5) << "accel scale factor " << axes[i] << ": " << sf.dump();
  }
  for (const auto& [name, value] : truth["accel"]["misalignment_arcsec"].items()) {
    const int row = name[0] - 'x';  // "yx": sensor y, input axis x
    const double e = normalised_error(acc["misalignment_arcsec"][name], K[row] * value.get<double>());
    en.push_back(e);
    EXPECT_LE(e, 1.5) << "accel misalignment " << name << ": " << acc["misalignment_arcsec"][name].dump();
  }
  // Over all the quantities the normalised errors must look like errors within
  // their uncertainties (for U at k = 2 the mean square is about 0.25).
  double ms = 0;
  for (double e : en) ms += e * e;
  ms /= static_cast<double>(en.size());
  EXPECT_LE(ms, 1.0);
  RecordProperty("mean_square_normalised_error", std::to_string(ms));
}

// ───────────── the simulator: a joint-simulation run with a 60 s GNSS outage ─────────────
//
// The GSIM/1 simulator through GsimSimulator (scenario, tactical IMU, DGNSS fixes,
// SIGNAL off for 60 s), the terminal switched to the external IMU and $GPFPD over
// its SDK link (TerminalControl), its output through TcpTerminalLink::next_nav and
// the simulator's 200 Hz truth through the driver. Both records are written as
// navcal CSV and the real binary's `analyze outage` measures the hold error; it
// must equal the terminal's error against the truth at cut + 60 s within the
// stated U, and with the tactical-grade IMU configured for the run (gyro bias
// 1 °/h, ARW 0.1 °/√h) the horizontal drift must lie within the 99.9 % band of
// the terminal's own 1σ at that epoch (its covariance, part of what the virtual
// station publishes about its devices), which in turn must carry at least the
// ARW's g·N·√(t⁵/20) = 1.78 m per axis. The distribution of that drift over
// seeds is checked in tests/drivers/test_virtual_terminal_nav.cpp.

namespace {

#ifdef NDEBUG
constexpr double kSimSpeed = 100.0;
#else
constexpr double kSimSpeed = 20.0;  // the unoptimised filter and synthesiser
#endif

// Appendix C style: 10 s at rest (the terminal levels from the specific force),
// then moving (it takes its heading from the GNSS course), accelerations and a turn every 20–40 s (they make the
// accelerometer biases and the tilt observable), then a straight cruise; the
// cut comes 30 s into it.
const char* const kScenario = R"({
  "start": {"gps_week": 2300, "gps_tow_s": 0},
  "initial": {"lat_deg": 39.9, "lon_deg": 116.4, "height_m": 50, "speed_mps": 0, "heading_deg": 45},
  "segments": [
    {"type": "accelerate", "duration_s": 10, "change": 0},
    {"type": "accelerate", "duration_s": 10, "change": 10},
    {"type": "heading", "duration_s": 30, "change": 90},
    {"type": "accelerate", "duration_s": 20, "change": 0},
    {"type": "heading", "duration_s": 30, "change": -120},
    {"type": "accelerate", "duration_s": 20, "change": -5},
    {"type": "heading", "duration_s": 20, "change": 60},
    {"type": "accelerate", "duration_s": 20, "change": 0},
    {"type": "heading", "duration_s": 20, "change": -45},
    {"type": "accelerate", "duration_s": 20, "change": 0},
    {"type": "heading", "duration_s": 20, "change": 90},
    {"type": "accelerate", "duration_s": 20, "change": 0},
    {"type": "heading", "duration_s": 20, "change": -60},
    {"type": "accelerate", "duration_s": 20, "change": 0},
    {"type": "heading", "duration_s": 10, "change": 30},
    {"type": "accelerate", "duration_s": 110, "change": 0}
  ]
})";
constexpr double kScenarioDuration_s = 400.0;
constexpr double kCutAfter_s = 320.0;   // scenario time of the cut (the last turn ends at 290 s)
constexpr double kOutage_s = 62.0;      // signal back just after the 60 s hold point

std::pair<std::string, int> split(const std::string& ep) { return {ep.substr(0, ep.rfind(':')), std::stoi(ep.substr(ep.rfind(':') + 1))}; }

/// Linear interpolation of the truth position at t (same-second neighbours).
Eigen::Vector3d enu_error_at(const std::vector<core::NavEpoch>& truth, const core::NavEpoch& e) {
  auto it = std::lower_bound(truth.begin(), truth.end(), e.t, [](const core::NavEpoch& a, core::GpsTimeNs t) { return a.t < t; });
  if (it == truth.end() || it == truth.begin()) throw std::runtime_error("no truth around the epoch");
  const core::NavEpoch& b = *it;
  const core::NavEpoch& a = *(it - 1);
  const double w = b.t == e.t ? 1.0 : static_cast<double>(e.t - a.t) / static_cast<double>(b.t - a.t);
  const double lat = a.lat_rad + w * (b.lat_rad - a.lat_rad), lon = a.lon_rad + w * (b.lon_rad - a.lon_rad);
  const double h = a.height_m + w * (b.height_m - a.height_m);
  // Small differences: metres along east, north and up.
  constexpr double kA = 6378137.0, kE2 = 6.69437999014e-3;
  const double s = std::sin(lat), RN = kA / std::sqrt(1 - kE2 * s * s), RM = RN * (1 - kE2) / (1 - kE2 * s * s);
  return {(e.lon_rad - lon) * (RN + h) * std::cos(lat), (e.lat_rad - lat) * (RM + h), e.height_m - h};
}

}  // namespace

TEST(StationDevices, SimulatorRunWithASixtySecondOutageIsMeasuredAgainstTheTruth) {
  drivers::emulators::VirtualStationConfig vc;
  vc.speed = kSimSpeed;
  vc.latitude_rad = core::deg_to_rad(kLatitude_deg);
  vc.height_m = kHeight_m;
  drivers::emulators::VirtualStation vs(vc);
  vs.start();

  // The terminal: external IMU, $GPFPD at 100 Hz (§7.2.5.1 c), over its SDK link.
  drivers::TerminalControlConfig cc;
  std::tie(cc.host, cc.port) = split(vs.terminal_sdk_endpoint());
  drivers::TerminalControl control(cc);
  control.connect();
  control.select_imu(drivers::ImuSource::External);
  control.set_output(drivers::OutputFormat::Gpfpd, 100.0);
  drivers::TcpTerminalLinkConfig lc;
  std::tie(lc.host, lc.port) = split(vs.terminal_endpoint());
  drivers::TcpTerminalLink link(lc);
  link.open();

  drivers::GsimSimulatorConfig sc;
  std::tie(sc.host, sc.port) = split(vs.simulator_endpoint());
  drivers::GsimSimulator sim(sc);
  sim.connect();
  drivers::SimulatorSafeGuard guard(sim);
  // The scenario starts on a whole second shortly after now on the station's clock,
  // so the terminal's own time line and the simulator's agree.
  const core::GpsTimeNs start = (vs.clock().now() / core::kNsPerSecond + 3) * core::kNsPerSecond;
  sim.load(kScenario, start);
  drivers::SimImuConfig imu;
  imu.rate_hz = 200.0;
  // Tactical grade (gyro bias about 1 °/h, ARW 0.1 °/√h; accelerometer bias a few
  // tenths of a mg, VRW 0.03 m/s/√h), constant biases: the published truth of the run.
  constexpr double mg = 1e-3 * core::kStandardGravity_mps2;
  imu.model.gyro.bias_radps = {core::dph_to_radps(1.0), core::dph_to_radps(-0.8), core::dph_to_radps(1.2)};
  imu.model.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(0.1);
  imu.model.accel.bias_mps2 = {0.3 * mg, -0.2 * mg, 0.4 * mg};
  imu.model.accel.vrw_mpspsqrts = 0.03 / 60.0;
  imu.seed = 21;
  sim.configure_imu(imu);
  drivers::SimGnssConfig gnss;  // DGNSS at 10 Hz, §5.6 defaults
  gnss.seed = 22;
  sim.configure_gnss(gnss);
  // The terminal's own 1σ per horizontal axis at each output epoch.
  std::mutex sigma_mutex;
  std::vector<std::pair<core::GpsTimeNs, Eigen::Vector2d>> terminal_sigma;
  vs.terminal().set_nav_output_observer([&](const drivers::emulators::TerminalNavOutput& o) {
    if (!o.sigma_position_enu_m.allFinite()) return;
    std::lock_guard<std::mutex> lock(sigma_mutex);
    terminal_sigma.emplace_back(o.epoch.t, o.sigma_position_enu_m.head<2>());
  });
  sim.arm();
  sim.run();

  const core::GpsTimeNs t_end = start + static_cast<core::GpsTimeNs>(kScenarioDuration_s * 1e9);
  std::vector<core::NavEpoch> truth;
  std::thread truth_reader([&] {
    while (truth.empty() || truth.back().t < t_end) {
      const auto e = sim.next_truth(60s);
      if (!e) break;
      truth.push_back(*e);
    }
  });
  // The outage, commanded on the simulator's scenario clock (its output may lag the
  // clock on a loaded machine; SIGNAL takes effect at the scenario time it is
  // given, so the cut is where it was asked for). The cut is bracketed by the
  // simulator's time just before and after the command.
  core::GpsTimeNs cut_before = 0, cut_after = 0;
  std::atomic<bool> cut{false}, restored{false};
  const core::GpsTimeNs t_cut = start + static_cast<core::GpsTimeNs>(kCutAfter_s * 1e9);
  std::string controller_error;
  std::thread controller([&] {
    try {
      const auto wait_sim = [&](core::GpsTimeNs t) {
        while (sim.time() < t) std::this_thread::sleep_for(2ms);
      };
      wait_sim(t_cut);
      cut_before = sim.time();
      sim.set_signal("ALL", false);
      cut_after = sim.time();
      cut = true;
      wait_sim(cut_after + static_cast<core::GpsTimeNs>(kOutage_s * 1e9));
      sim.set_signal("ALL", true);
      restored = true;
    } catch (const std::exception& ex) {
      controller_error = ex.what();
    }
  });
  std::vector<core::NavEpoch> nav;
  while (nav.empty() || nav.back().t < t_end - core::kNsPerSecond) {
    const auto e = link.next_nav(30s);
    if (!e) break;
    nav.push_back(*e);
  }
  controller.join();
  truth_reader.join();
  ASSERT_FALSE(nav.empty());
  ASSERT_GE(nav.back().t, t_end - core::kNsPerSecond) << "the terminal went silent after " << nav.size() << " epochs";
  sim.stop();
  ASSERT_TRUE(cut && restored) << controller_error;
  ASSERT_GE(truth.size(), static_cast<std::size_t>(kScenarioDuration_s * 200 * 0.99))
      << "truth received " << sim.counters().truth_received << ", dropped " << sim.counters().truth_dropped
      << ", emulator truth epochs " << vs.simulator().counters().truth_epochs << ", slow clients dropped "
      << vs.simulator().counters().slow_clients_dropped << ", last truth at " << (truth.empty() ? 0.0 : static_cast<double>(truth.back().t - start) * 1e-9) << " s";
  // The cut as the terminal saw it: after the last fix, i.e. within [cut_before, cut_after].
  const double bracket_s = static_cast<double>(cut_after - cut_before) * 1e-9;
  EXPECT_LT(bracket_s, 2.0);
  const core::GpsTimeNs t_cut_used = cut_after;

  // Status: aided before the cut, inertial-only through the outage (after the 1 s fix timeout).
  std::size_t aided_before = 0, inertial_during = 0, during = 0;
  for (const auto& e : nav) {
    if (e.t < t_cut_used - 10 * core::kNsPerSecond && e.t > start + 120 * core::kNsPerSecond)
      aided_before += e.solution != core::NavSolution::InertialOnly && e.solution != core::NavSolution::None;
    if (e.t > t_cut_used + 2 * core::kNsPerSecond && e.t < t_cut_used + 59 * core::kNsPerSecond) {
      ++during;
      inertial_during += e.solution == core::NavSolution::InertialOnly;
    }
  }
  EXPECT_GT(aided_before, 100u);
  EXPECT_GT(during, 5000u);
  EXPECT_EQ(inertial_during, during);

  // The terminal's own errors, directly: aided before the cut, and at cut + 60 s.
  double aided_ss = 0;
  std::size_t aided_n = 0;
  const core::NavEpoch* at60 = nullptr;
  for (const auto& e : nav) {
    if (e.t > t_cut_used - 60 * core::kNsPerSecond && e.t < t_cut_used - core::kNsPerSecond) {
      const Eigen::Vector3d d = enu_error_at(truth, e);
      aided_ss += d.head<2>().squaredNorm();
      ++aided_n;
    }
    if (!at60 && e.t >= t_cut_used + 60 * core::kNsPerSecond) at60 = &e;
  }
  ASSERT_NE(at60, nullptr);
  ASSERT_GT(aided_n, 1000u);
  const double aided_h_rms = std::sqrt(aided_ss / static_cast<double>(aided_n));
  EXPECT_LT(aided_h_rms, 2.0 * 0.5 * std::sqrt(2.0)) << "aided horizontal RMS against DGNSS fixes of 0.5 m per axis";
  const Eigen::Vector3d d60 = enu_error_at(truth, *at60);

  // The records, and the binary's analysis of them.
  const fs::path dir = fs::temp_directory_path() / ("navcal-outage-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    std::ofstream t(dir / "truth.csv"), r(dir / "terminal.csv");
    drivers::formats::write_nav_csv(t, truth);
    // navcal CSV has no solution column: the epochs while the terminal aligned
    // ($GPFPD status 0x01, no position yet) are left out, as a lab would.
    std::vector<core::NavEpoch> navigating;
    for (const auto& e : nav)
      if (e.solution != core::NavSolution::None) navigating.push_back(e);
    drivers::formats::write_nav_csv(r, navigating);
  }
  const auto cut_wt = core::week_tow_from_gps_time(t_cut_used);
  char cut_tow[64];
  std::snprintf(cut_tow, sizeof cut_tow, "%.9f", cut_wt.tow_s);
  int status = 0;
  const std::string out = run_capture(std::string(NAVCAL_BIN) + " analyze outage --truth " + (dir / "truth.csv").string() +
                                          " --terminal " + (dir / "terminal.csv").string() + " --cut-tow " + cut_tow +
                                          " --at 60 --u-position 0.01 --u-time-tag-s 0.001 --json",
                                      status);
  fs::remove_all(dir);
  ASSERT_EQ(status, 0) << out;
  const json a = json::parse(out);
  const json& h = a["hold"][0];
  ASSERT_TRUE(h["available"].get<bool>()) << a.dump();
  const double horizontal = h["horizontal_m"].get<double>();
  const double e3 = h["error_3d_m"].get<double>(), U = h["error_3d_U_m"].get<double>();
  std::printf("outage: aided horizontal RMS %.3f m; after 60 s: horizontal %.3f m, 3-D %.3f ± %.3f m (direct %.3f m)\n",
              aided_h_rms, horizontal, e3, U, d60.norm());
  EXPECT_GT(U, 0.0);
  EXPECT_LE(std::abs(e3 - d60.norm()), U) << a.dump();
  EXPECT_NEAR(horizontal, d60.head<2>().norm(), 0.01);
  // The drift against the terminal's own 1σ at that epoch: a horizontal error
  // with 1σ s per axis exceeds s·√(2·ln 1000) = 3.72·s with probability 0.1 %,
  // and falls below s·√0.002 = 0.045·s with probability 0.1 %.
  vs.terminal().set_nav_output_observer(nullptr);
  Eigen::Vector2d sigma60 = Eigen::Vector2d::Constant(core::NavEpoch::kNaN);
  {
    std::lock_guard<std::mutex> lock(sigma_mutex);
    for (const auto& [t, sg] : terminal_sigma)
      if (t == at60->t) sigma60 = sg;
  }
  ASSERT_TRUE(sigma60.allFinite()) << "no terminal covariance at the 60 s epoch";
  const double s_axis = sigma60.maxCoeff();
  const double arw_floor = core::kStandardGravity_mps2 * core::dpsh_to_radpssqrt(0.1) * std::sqrt(std::pow(60.0, 5) / 20.0);
  std::printf("outage: terminal 1σ at 60 s: east %.2f m, north %.2f m (ARW alone %.2f m per axis)\n", sigma60.x(), sigma60.y(),
              arw_floor);
  EXPECT_GE(sigma60.minCoeff(), arw_floor);
  EXPECT_LT(horizontal, 3.72 * s_axis);
  EXPECT_GT(horizontal, 0.045 * sigma60.minCoeff());
  RecordProperty("outage_60s_horizontal_m", std::to_string(horizontal));
  RecordProperty("outage_60s_terminal_sigma_axis_m", std::to_string(s_axis));
}
