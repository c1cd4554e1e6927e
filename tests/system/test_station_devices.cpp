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

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "navcal/core/turntable_analysis.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/drivers/formats/turntable_record.hpp"
#include "navcal/drivers/modbus_turntable.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"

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
  void dwell(const std::string& step, core::TurntableTest test, core::AxisUp o, double heading_rad, double seconds,
             std::vector<core::TurntableRow>& rows) {
    link->discard_pending();
    std::int64_t t_first = 0;
    std::size_t n = 0;
    for (;;) {
      const auto s = link->next_imu(5000ms);
      if (!s) throw std::runtime_error("the terminal went silent during " + step);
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
