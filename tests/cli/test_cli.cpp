// The command line end to end: the real navcal binary on files written to a
// temporary directory; exit status, stdout JSON and stderr messages checked.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "navcal/core/earth.hpp"
#include "navcal/core/imu_error_model.hpp"
#include "navcal/core/orientation.hpp"
#include "navcal/core/turntable_estimators.hpp"
#include "navcal/core/units.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace navcal;

namespace {

struct Result {
  int status = -1;
  std::string out, err;
  json j() const { return json::parse(out); }
};

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() /
          ("navcal-cli-" + std::to_string(::getpid()) + "-" +
           std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
    fs::create_directories(dir);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }

  std::string path(const std::string& name) const { return (dir / name).string(); }

  void write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name), std::ios::binary) << text;
  }
  static std::string read(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

  /// Runs navcal with `args` (already quoted where needed).
  Result run(const std::string& args) const {
    const std::string out = path("stdout.txt"), err = path("stderr.txt");
    const std::string cmd = std::string("'") + NAVCAL_BIN + "' " + args + " >'" + out + "' 2>'" + err + "'";
    const int rc = std::system(cmd.c_str());
    Result r;
    r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    r.out = read(out);
    r.err = read(err);
    return r;
  }

  fs::path dir;
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  for (std::string c; std::getline(ss, c, ',');) f.push_back(c);
  return f;
}

std::vector<std::vector<std::string>> read_csv(const std::string& p) {
  std::ifstream in(p);
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) rows.push_back(split(line));
  return rows;
}

void write_csv(const std::string& p, const std::vector<std::vector<std::string>>& rows) {
  std::ofstream out(p);
  for (const auto& r : rows) {
    for (std::size_t i = 0; i < r.size(); ++i) out << (i ? "," : "") << r[i];
    out << '\n';
  }
}

std::string fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

constexpr const char* kScenario = R"({
  "start": {"gps_week": 2300, "gps_tow_s": 100000},
  "initial": {"lat_deg": 39.9, "lon_deg": 116.3, "height_m": 50, "speed_mps": 5,
              "roll_deg": 1.5, "pitch_deg": 2, "heading_deg": 30},
  "segments": [{"type": "accelerate", "duration_s": 20, "change": 10},
               {"type": "heading", "duration_s": 30, "change": 90},
               {"type": "pitch", "duration_s": 5, "change": 3},
               {"type": "accelerate", "duration_s": 45, "change": 0}]})";

// ──────────────────────────── scenario ────────────────────────────

// Guards the truth.csv contract: the columns in order, one row per epoch from
// the start, the first row the initial state; --imu writes the IMU file.
TEST_F(Cli, ScenarioWritesTruthAndImu) {
  write("s.json", kScenario);
  write("e.json", R"({"gyro": {"bias_dph": [1, 2, 3], "arw_dpsh": 0.05}, "accel": {"bias_mg": [0.1, 0.2, 0.3]}})");
  const Result r = run("scenario --scenario " + path("s.json") + " --rate-hz 50 --out " + path("truth.csv") + " --imu " +
                       path("imu.csv") + " --imu-errors " + path("e.json") + " --seed 5 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto rows = read_csv(path("truth.csv"));
  ASSERT_FALSE(rows.empty());
  const std::vector<std::string> header = {"gps_week", "gps_tow_s", "lat_deg", "lon_deg", "height_m", "ve_mps",
                                           "vn_mps", "vu_mps", "heading_deg", "pitch_deg", "roll_deg"};
  EXPECT_EQ(rows[0], header);
  ASSERT_EQ(rows.size(), 1u + 100u * 50u + 1u);  // header + epochs 0 … 100 s at 50 Hz
  const auto& first = rows[1];
  EXPECT_EQ(first[0], "2300");
  EXPECT_DOUBLE_EQ(std::stod(first[1]), 100000.0);
  EXPECT_NEAR(std::stod(first[2]), 39.9, 1e-10);
  EXPECT_NEAR(std::stod(first[3]), 116.3, 1e-10);
  EXPECT_NEAR(std::stod(first[4]), 50.0, 1e-4);
  // Speed 5 m/s along body x: heading 30°, pitch 2°.
  const double h = core::deg_to_rad(30), p = core::deg_to_rad(2);
  EXPECT_NEAR(std::stod(first[5]), 5 * std::cos(p) * std::sin(h), 1e-4);
  EXPECT_NEAR(std::stod(first[6]), 5 * std::cos(p) * std::cos(h), 1e-4);
  EXPECT_NEAR(std::stod(first[7]), 5 * std::sin(p), 1e-4);
  EXPECT_NEAR(std::stod(first[8]), 30.0, 1e-7);
  EXPECT_NEAR(std::stod(first[9]), 2.0, 1e-7);
  EXPECT_NEAR(std::stod(first[10]), 1.5, 1e-7);
  EXPECT_NEAR(std::stod(rows.back()[1]), 100100.0, 1e-9);

  const auto imu = read_csv(path("imu.csv"));
  ASSERT_EQ(imu.size(), 1u + 100u * 50u);  // one sample per interval
  EXPECT_EQ(imu[0][0], "gps_week");
  EXPECT_EQ(imu[0][2], "gyro_x_dps");
  EXPECT_EQ(imu[0][7], "accel_z_mps2");
  EXPECT_NEAR(std::stod(imu[1][1]), 100000.02, 1e-9);
  // Roughly level: z specific force ≈ g.
  EXPECT_NEAR(std::stod(imu[1][7]), 9.80, 0.05);
  EXPECT_EQ(r.j()["epochs"], 5001);
}

// Guards the refusal of a pitch reaching 90°: exit 2, the message names the segment.
TEST_F(Cli, ScenarioPitchNinetyRefused) {
  std::string s = kScenario;
  s.replace(s.find("\"change\": 3"), 11, "\"change\": 88");
  write("p.json", s);
  const Result r = run("scenario --scenario " + path("p.json") + " --out " + path("t.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("segment 2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("pitch"), std::string::npos) << r.err;
}

// Guards that a typo in the error model is refused, not silently zero.
TEST_F(Cli, ScenarioUnknownErrorFieldRefused) {
  write("s.json", kScenario);
  write("e.json", R"({"gyro": {"bias_dps": [1, 2, 3]}})");
  const Result r = run("scenario --scenario " + path("s.json") + " --out " + path("t.csv") + " --imu " + path("i.csv") +
                       " --imu-errors " + path("e.json"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("gyro.bias_dps"), std::string::npos) << r.err;
}

// ──────────────────────────── analyze imu ────────────────────────────

/// A synthetic turntable raw record in the `analyze imu` layout.
class TurntableRecord {
 public:
  TurntableRecord(const core::GyroErrorModel& g, Eigen::Vector3d accel_bias, double lat_rad, std::uint64_t seed)
      : lat_(lat_rad), g_(core::normal_gravity_mps2(lat_rad, 0.0)), accel_bias_(accel_bias), gyro_(g, seed), rng_(seed + 1) {
    text_ = "time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps,gyro_y_dps,gyro_z_dps,"
            "accel_x_mps2,accel_y_mps2,accel_z_mps2\n";
  }
  /// The table turns at `rate` right-handed about up, so the azimuth is ψ0 − rate·t.
  void step(const std::string& name, const char* test, core::AxisUp o, double heading0_deg, double rate_dps,
            double duration_s, double dt = 0.02) {
    const Eigen::Vector3d w_ie_n = core::earth_rate_enu_radps(lat_);
    const double rate = core::dps_to_radps(rate_dps);
    const int n = static_cast<int>(std::round(duration_s / dt));
    std::normal_distribution<double> nd(0.0, 1e-3);
    const Eigen::Vector3d up_b = core::up_in_body(o);
    char buf[512];
    for (int k = 0; k < n; ++k) {
      const double t = k * dt;
      const double psi = core::deg_to_rad(heading0_deg) - rate * t;
      const Eigen::Matrix3d C = core::C_b_n_on_table(o, psi);
      const Eigen::Vector3d w = gyro_.sample(C.transpose() * (w_ie_n + Eigen::Vector3d(0, 0, rate)), dt);
      Eigen::Vector3d f = accel_bias_ + g_ * up_b;
      for (int i = 0; i < 3; ++i) f[i] += nd(rng_);
      std::snprintf(buf, sizeof buf, "%.17g,%s,%s,%s,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", clock_ + t,
                    name.c_str(), test, std::string(core::to_string(o)).c_str(), heading0_deg, rate_dps,
                    core::radps_to_dps(w[0]), core::radps_to_dps(w[1]), core::radps_to_dps(w[2]), f[0], f[1], f[2]);
      text_ += buf;
    }
    clock_ += duration_s + 5.0;
  }
  void rate_steps() {
    for (core::AxisUp o : {core::AxisUp::PlusX, core::AxisUp::PlusY, core::AxisUp::PlusZ})
      for (double dps : {-100.0, -50.0, -20.0, 20.0, 50.0, 100.0})
        step("rate " + std::string(core::to_string(o)) + " " + std::to_string(static_cast<int>(dps)), "rate", o, 0.0, dps,
             360.0 / std::abs(dps) + 0.37);
  }
  void four_position() {
    for (int k = 0; k < 4; ++k) step("4pos-" + std::to_string(k), "four_position", core::AxisUp::PlusZ, 10.0 + 90.0 * k, 0.0, 60.0);
  }
  void six_position() {
    for (core::AxisUp o : {core::AxisUp::PlusX, core::AxisUp::MinusX, core::AxisUp::PlusY, core::AxisUp::MinusY,
                           core::AxisUp::PlusZ, core::AxisUp::MinusZ})
      step("6pos " + std::string(core::to_string(o)), "six_position", o, 0.0, 0.0, 10.0);
  }
  const std::string& text() const { return text_; }

 private:
  double lat_, g_;
  Eigen::Vector3d accel_bias_;
  core::GyroSynthesizer gyro_;
  std::mt19937_64 rng_;
  double clock_ = 100.0;
  std::string text_;
};

core::GyroErrorModel gyro_truth() {
  core::GyroErrorModel g;
  g.scale_factor_error = {120e-6, -60e-6, 40e-6};
  g.bias_radps = {core::dph_to_radps(0.5), core::dph_to_radps(-0.3), core::dph_to_radps(0.8)};
  g.misalignment_rad << 0, 4e-4, -7e-4, 9e-4, 0, 2e-4, -3e-4, 6e-4, 0;
  g.arw_radpsqrts = core::dpsh_to_radpssqrt(0.01);
  return g;
}

// Guards the analysis chain from a file: the known scale-factor errors, biases and
// accelerometer biases are recovered within the stated U, in the contract's units.
TEST_F(Cli, AnalyzeImuRecoversKnownErrors) {
  const double lat = 30.5;
  TurntableRecord rec(gyro_truth(), {0.015, -0.01, 0.02}, core::deg_to_rad(lat), 11);
  rec.six_position();
  rec.rate_steps();
  rec.four_position();
  write("r.csv", rec.text());
  const Result r = run("analyze imu --input " + path("r.csv") + " --latitude 30.5 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  const double sf_ppm[3] = {120, -60, 40}, bias_dph[3] = {0.5, -0.3, 0.8}, abias[3] = {0.015, -0.01, 0.02};
  const char* ax[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    const json& s = j["gyro"]["scale_factor"][ax[i]];
    ASSERT_TRUE(s.is_object()) << j.dump(2);
    EXPECT_NEAR(s["K_error_ppm"].get<double>(), sf_ppm[i], s["U_ppm"].get<double>()) << ax[i];
    EXPECT_NEAR(s["K"].get<double>(), 1 + sf_ppm[i] * 1e-6, s["U_ppm"].get<double>() * 1e-6);
    EXPECT_GT(s["k"].get<double>(), 1.9);
    for (const char* key : {"nonlinearity_ppm", "asymmetry_ppm"}) EXPECT_TRUE(s.contains(key));
    const json& b = j["gyro"]["bias_dph"][ax[i]];
    EXPECT_NEAR(b["value"].get<double>(), bias_dph[i], b["U"].get<double>()) << ax[i];
    const json& a = j["accel"]["bias_mps2"][ax[i]];
    EXPECT_NEAR(a["value"].get<double>(), abias[i], a["U"].get<double>()) << ax[i];
    EXPECT_NEAR(j["accel"]["scale_factor"][ax[i]]["K_error_ppm"].get<double>(), 0.0,
                j["accel"]["scale_factor"][ax[i]]["U_ppm"].get<double>());
  }
  // L_yx = 9e-4 rad ≈ 185.6″.
  const json& yx = j["gyro"]["misalignment_arcsec"]["yx"];
  EXPECT_NEAR(yx["value"].get<double>(), core::rad_to_arcsec(9e-4), yx["U"].get<double>());
  EXPECT_TRUE(j["accel"]["misalignment_arcsec"].contains("zy"));

  // The table view prints the same, rounded.
  const Result t = run("analyze imu --input " + path("r.csv") + " --latitude 30.5");
  ASSERT_EQ(t.status, 0) << t.err;
  EXPECT_NE(t.out.find("gyro scale factor error x"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("±"), std::string::npos);
}

// Guards the presence rule: a record without four-position or six-position steps
// gives the scale factor and no bias or accelerometer result — not an error.
TEST_F(Cli, AnalyzeImuMissingStepOmitsItem) {
  TurntableRecord rec(gyro_truth(), {0, 0, 0}, core::deg_to_rad(30.5), 3);
  rec.rate_steps();
  write("r.csv", rec.text());
  const Result r = run("analyze imu --input " + path("r.csv") + " --latitude 30.5 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  EXPECT_TRUE(j["gyro"].contains("scale_factor"));
  EXPECT_TRUE(j["gyro"].contains("misalignment_arcsec"));
  EXPECT_FALSE(j["gyro"].contains("bias_dph")) << j["gyro"].dump(2);
  EXPECT_FALSE(j["accel"].contains("bias_mps2"));
  EXPECT_TRUE(j["absent"].contains("gyro.bias_dph")) << j["absent"].dump();
  EXPECT_TRUE(j["absent"].contains("accel"));
}

// Guards "errors name the file, line and column": a non-numeric cell and an
// unsorted time tag each give exit 2 and point at the line.
TEST_F(Cli, AnalyzeImuMalformedRecordNamesLineAndColumn) {
  TurntableRecord rec(gyro_truth(), {0, 0, 0}, core::deg_to_rad(30.5), 3);
  rec.four_position();
  std::vector<std::string> lines;
  {
    std::stringstream ss(rec.text());
    for (std::string l; std::getline(ss, l);) lines.push_back(l);
  }
  auto save = [&](const std::string& name, const std::vector<std::string>& ls) {
    std::string t;
    for (const auto& l : ls) t += l + "\n";
    write(name, t);
  };
  // Line 5 (header is line 1): gyro_y_dps not a number.
  auto bad = lines;
  auto f = split(bad[4]);
  f[7] = "0.0x1";
  bad[4] = f[0];
  for (std::size_t i = 1; i < f.size(); ++i) bad[4] += "," + f[i];
  save("bad.csv", bad);
  Result r = run("analyze imu --input " + path("bad.csv") + " --latitude 30.5 --json");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 5"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("gyro_y_dps"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << "no number printed from a bad record";

  // Lines 10 and 11 swapped: the time at line 11 goes backwards.
  auto unsorted = lines;
  std::swap(unsorted[9], unsorted[10]);
  save("unsorted.csv", unsorted);
  r = run("analyze imu --input " + path("unsorted.csv") + " --latitude 30.5");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("line 11"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("time_s"), std::string::npos) << r.err;

  // NaN is not a number either.
  auto nan = lines;
  f = split(nan[2]);
  f[9] = "nan";
  nan[2] = f[0];
  for (std::size_t i = 1; i < f.size(); ++i) nan[2] += "," + f[i];
  save("nan.csv", nan);
  r = run("analyze imu --input " + path("nan.csv") + " --latitude 30.5");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("line 3, column accel_x_mps2"), std::string::npos) << r.err;
}

// ──────────────────────────── analyze allan ────────────────────────────

// Guards the noise-term readout: white rate noise of a known angle random walk
// gives that ARW (the ±1σ band of ~10⁵ samples is a few per cent).
TEST_F(Cli, AnalyzeAllanWhiteNoiseArw) {
  const double arw_dpsh = 0.1, dt = 0.01;
  const double sigma_dps = (arw_dpsh / 60.0) / std::sqrt(dt);
  std::mt19937_64 rng(42);
  std::normal_distribution<double> nd(0.0, sigma_dps);
  std::string t = "time_s,gyro_z_dps\n";
  char buf[96];
  for (int k = 0; k < 200000; ++k) {
    std::snprintf(buf, sizeof buf, "%.2f,%.10g\n", k * dt, 0.004 + nd(rng));
    t += buf;
  }
  write("static.csv", t);
  const Result r = run("analyze allan --input " + path("static.csv") + " --column gyro_z_dps --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  ASSERT_FALSE(j["angle_random_walk_dpsh"].is_null()) << j.dump(2);
  EXPECT_NEAR(j["angle_random_walk_dpsh"].get<double>(), arw_dpsh, 0.05 * arw_dpsh);
  ASSERT_EQ(j["tau_s"].size(), j["adev"].size());
  EXPECT_EQ(j["tau_s"].size(), j["adev_low"].size());
  EXPECT_NEAR(j["tau_s"][0].get<double>(), dt, 1e-9);
  EXPECT_NEAR(j["adev"][0].get<double>(), sigma_dps, 0.02 * sigma_dps);  // in the column's unit (°/s)
  EXPECT_DOUBLE_EQ(j["bias_stability_dph"]["smoothing_s"].get<double>(), 10.0);
  // White noise averaged over 10 s: σ/√1000 samples.
  EXPECT_NEAR(j["bias_stability_dph"]["value"].get<double>(), sigma_dps * 3600 / std::sqrt(1000.0), 0.3 * sigma_dps * 3600 / std::sqrt(1000.0));
  EXPECT_TRUE(j.contains("rate_random_walk_dphsh"));
  EXPECT_TRUE(j.contains("bias_instability_dph"));

  const Result missing = run("analyze allan --input " + path("static.csv") + " --column gyro_q_dps");
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("gyro_q_dps"), std::string::npos);
}

// ──────────────────────────── analyze nav / outage / road ────────────────────────────

class CliNav : public Cli {
 protected:
  void SetUp() override {
    Cli::SetUp();
    write("s.json", kScenario);
    const Result r = run("scenario --scenario " + path("s.json") + " --rate-hz 10 --out " + path("truth.csv"));
    ASSERT_EQ(r.status, 0) << r.err;
    truth = read_csv(path("truth.csv"));
  }
  /// A copy of the truth with `dh` added to the height and `dve` to the east velocity.
  std::string perturbed(const std::string& name, double dh, double dve) {
    auto rows = truth;
    for (std::size_t i = 1; i < rows.size(); ++i) {
      rows[i][4] = fixed(std::stod(rows[i][4]) + dh, 4);
      rows[i][5] = fixed(std::stod(rows[i][5]) + dve, 4);
    }
    write_csv(path(name), rows);
    return path(name);
  }
  std::vector<std::vector<std::string>> truth;
};

// Guards formulas (1) and (7): a constant 1.5 m height error and 0.2 m/s east
// velocity error give exactly those deviations; attitude is untouched.
TEST_F(CliNav, NavKnownDeviation) {
  const std::string t1 = perturbed("t1.csv", 1.5, 0.2);
  const Result r = run("analyze nav --truth " + path("truth.csv") + " --terminal " + t1 + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json run0 = r.j()["runs"][0];
  EXPECT_EQ(run0["epochs"], truth.size() - 1);
  EXPECT_EQ(run0["rejected_lines"], 0);
  EXPECT_NEAR(run0["position"]["deviation_m"].get<double>(), 1.5, 1e-3);
  EXPECT_NEAR(run0["position"]["up"]["mean"].get<double>(), 1.5, 1e-3);
  EXPECT_NEAR(run0["position"]["vertical_rms_m"].get<double>(), 1.5, 1e-3);
  EXPECT_LT(run0["position"]["horizontal_rms_m"].get<double>(), 1e-3);
  EXPECT_NEAR(run0["velocity"]["deviation_mps"].get<double>(), 0.2, 1e-3);
  EXPECT_NEAR(run0["velocity"]["east"]["mean"].get<double>(), 0.2, 1e-3);
  EXPECT_TRUE(run0["velocity"].contains("deviation_literal"));
  EXPECT_LT(run0["attitude"]["deviation_deg"].get<double>(), 1e-6);
  EXPECT_FALSE(r.j().contains("precision")) << "precision needs two runs";
}

// Guards formula (2): with runs of mean up-error 1 m and 3 m, s_U = √2 m.
TEST_F(CliNav, NavPrecisionWithTwoTerminals) {
  const std::string a = perturbed("a.csv", 1.0, 0.0), b = perturbed("b.csv", 3.0, 0.0);
  const Result r = run("analyze nav --truth " + path("truth.csv") + " --terminal " + a + " --terminal " + b + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  ASSERT_EQ(j["runs"].size(), 2u);
  ASSERT_TRUE(j.contains("precision")) << j.dump(2);
  EXPECT_NEAR(j["precision"]["position_m"].get<double>(), std::sqrt(2.0), 1e-3);
  EXPECT_NEAR(j["precision"]["velocity_mps"].get<double>(), 0.0, 1e-3);
  EXPECT_NEAR(j["precision"]["attitude_deg"].get<double>(), 0.0, 1e-6);
}

// Guards the deviation budgets on the command line: U and k beside each deviation,
// the components listed, the Type B inputs from the --u-* flags raising U, and
// the flags' values checked.
TEST_F(CliNav, NavDeviationUncertainty) {
  const std::string t1 = perturbed("t1.csv", 1.5, 0.2);
  const Result plain = run("analyze nav --truth " + path("truth.csv") + " --terminal " + t1 + " --json");
  ASSERT_EQ(plain.status, 0) << plain.err;
  const json p0 = plain.j()["runs"][0]["position"];
  ASSERT_TRUE(p0.contains("deviation_U_m")) << p0.dump(2);
  ASSERT_EQ(p0["deviation_budget"].size(), 1u);  // batch means only
  EXPECT_EQ(p0["deviation_budget"][0]["type"], "A");
  const Result withu = run("analyze nav --truth " + path("truth.csv") + " --terminal " + t1 +
                           " --u-position 0.02,0.02,0.05 --u-velocity 0.01 --u-attitude-deg 0.01 --u-time-tag-s 0.001 --json");
  ASSERT_EQ(withu.status, 0) << withu.err;
  const json p1 = withu.j()["runs"][0]["position"];
  // A constant 1.5 m up error: first order, the reference's up uncertainty enters in full.
  EXPECT_GE(p1["deviation_U_m"].get<double>(), 2 * 0.05 - 1e-9);
  EXPECT_EQ(p1["deviation_k"], 2.0);
  bool up = false;
  for (const auto& c : p1["deviation_budget"]) up = up || c["name"] == "reference position up";
  EXPECT_TRUE(up) << p1.dump(2);
  EXPECT_GT(withu.j()["runs"][0]["velocity"]["deviation_U_mps"].get<double>(), 0.0);
  // The readable table shows value ± U.
  const Result table = run("analyze nav --truth " + path("truth.csv") + " --terminal " + t1 + " --u-position 0.05");
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_NE(table.out.find("1.50 ± 0.10"), std::string::npos) << table.out;
  for (const char* bad : {"--u-position -1", "--u-position 1,2", "--u-attitude-deg x", "--batches 1", "--batches 2.5"}) {
    const Result r = run("analyze nav --truth " + path("truth.csv") + " --terminal " + t1 + " " + bad);
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_NE(r.err.find(std::string(bad).substr(0, std::string(bad).find(' '))), std::string::npos) << r.err;
  }
}

// Guards: with several terminals a damaged one is named by its file.
TEST_F(CliNav, NavNamesTheDamagedTerminal) {
  const std::string a = perturbed("a.csv", 1.0, 0.0);
  auto rows = truth;
  std::swap(rows[20], rows[21]);  // two epochs out of order
  write_csv(path("dup.csv"), rows);
  const Result r = run("analyze nav --truth " + path("truth.csv") + " --terminal " + a + " --terminal " + path("dup.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("dup.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("earlier than the previous"), std::string::npos) << r.err;
}

// Guards "a truth that does not cover the terminal's span" → exit 2.
TEST_F(CliNav, NavTruthNotCoveringIsRefused) {
  auto shortened = truth;
  shortened.resize(truth.size() / 2);
  write_csv(path("short.csv"), shortened);
  const Result r = run("analyze nav --truth " + path("short.csv") + " --terminal " + path("truth.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(r.out.empty());
}

// Guards formula (9): an error growing 0.5 m/s in height from the cut gives 5 m
// at 10 s and 15 m at 30 s; a hold time beyond the record is unavailable.
TEST_F(CliNav, OutageHold) {
  const double cut = 100050.0;
  auto rows = truth;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const double tow = std::stod(rows[i][1]);
    if (tow > cut) rows[i][4] = fixed(std::stod(rows[i][4]) + 0.5 * (tow - cut), 4);
  }
  write_csv(path("out.csv"), rows);
  const Result r = run("analyze outage --truth " + path("truth.csv") + " --terminal " + path("out.csv") +
                       " --cut-tow 100050 --at 10,30,600 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  EXPECT_DOUBLE_EQ(j["cut_tow_s"].get<double>(), cut);
  ASSERT_EQ(j["hold"].size(), 3u);
  EXPECT_DOUBLE_EQ(j["hold"][0]["after_s"].get<double>(), 10.0);
  EXPECT_NEAR(j["hold"][0]["error_3d_m"].get<double>(), 5.0, 2e-3);
  EXPECT_NEAR(j["hold"][0]["vertical_m"].get<double>(), 5.0, 2e-3);
  EXPECT_LT(j["hold"][0]["horizontal_m"].get<double>(), 1e-3);
  EXPECT_NEAR(j["hold"][0]["max_3d_m"].get<double>(), 5.0, 2e-3);
  EXPECT_GT(j["hold"][0]["rms_3d_m"].get<double>(), 2.0);
  EXPECT_LT(j["hold"][0]["rms_3d_m"].get<double>(), 5.0);
  EXPECT_NEAR(j["hold"][1]["error_3d_m"].get<double>(), 15.0, 2e-3);
  EXPECT_FALSE(j["hold"][2]["available"].get<bool>());
  EXPECT_TRUE(j["hold"][2]["error_3d_m"].is_null());

  // Without --cut-tow the cut must come from an inertial-only status, which CSV lacks.
  const Result nocut = run("analyze outage --truth " + path("truth.csv") + " --terminal " + path("out.csv"));
  EXPECT_EQ(nocut.status, 2) << nocut.out;
}

// Guards the road method's warning: 1001 aligned points (< 1200) → a warning in
// the JSON and on stderr; the run fields are those of `nav`.
TEST_F(CliNav, RoadWarnsWithFewPoints) {
  const std::string dut = perturbed("dut.csv", 0.7, 0.0);
  const Result r = run("analyze road --reference " + path("truth.csv") + " --terminal " + dut + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  EXPECT_EQ(j["points"], 1001);
  EXPECT_TRUE(j["few_points_warning"].get<bool>());
  ASSERT_FALSE(j["warnings"].empty());
  EXPECT_NE(j["warnings"][0].get<std::string>().find("1200"), std::string::npos);
  EXPECT_NE(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_NEAR(j["position_deviation_m"].get<double>(), 0.7, 2e-3);
  EXPECT_NEAR(j["position"]["deviation_m"].get<double>(), 0.7, 2e-3);
  EXPECT_TRUE(j.contains("attitude_deviation_deg"));
  EXPECT_NEAR(j["station"]["lat_deg"].get<double>(), 39.9, 1e-9);
}

/// A $GPFPD line with its checksum.
std::string gpfpd(const std::vector<std::string>& truth_row, double dh, const char* status) {
  char body[512];
  std::snprintf(body, sizeof body, "GPFPD,%s,%s,%.3f,%.3f,%.3f,%.8f,%.8f,%.2f,%.3f,%.3f,%.3f,0.000,10,10,%s",
                truth_row[0].c_str(), truth_row[1].c_str(), std::stod(truth_row[8]), std::stod(truth_row[9]),
                std::stod(truth_row[10]), std::stod(truth_row[2]), std::stod(truth_row[3]), std::stod(truth_row[4]) + dh,
                std::stod(truth_row[5]), std::stod(truth_row[6]), std::stod(truth_row[7]), status);
  unsigned char x = 0;
  for (const char* c = body; *c; ++c) x ^= static_cast<unsigned char>(*c);
  char line[600];
  std::snprintf(line, sizeof line, "$%s*%02X\r\n", body, x);
  return line;
}

// Guards the cut found from the terminal's status: a $GPFPD record that turns
// inertial-only (status 02) at TOW 100050 with a height error growing 0.5 m/s
// from there; one line with a broken checksum is rejected and counted.
TEST_F(CliNav, OutageCutFromGpfpdStatus) {
  const double cut = 100050.0;
  std::string rec;
  for (std::size_t i = 1; i < truth.size(); ++i) {
    const double tow = std::stod(truth[i][1]);
    std::string line = gpfpd(truth[i], tow > cut ? 0.5 * (tow - cut) : 0.0, tow >= cut ? "02" : "04");
    if (i == 7) line[line.size() - 3] = line[line.size() - 3] == '0' ? '1' : '0';  // damage the checksum
    rec += line;
  }
  write("dut.txt", rec);
  const Result r = run("analyze outage --truth " + path("truth.csv") + " --terminal " + path("dut.txt") + " --format gpfpd --at 10,30 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  EXPECT_TRUE(j["cut_detected"].get<bool>());
  EXPECT_NEAR(j["cut_tow_s"].get<double>(), cut, 1e-6);
  EXPECT_EQ(j["rejected_lines"], 1);
  EXPECT_NEAR(j["hold"][0]["error_3d_m"].get<double>(), 5.0, 0.02);
  EXPECT_NEAR(j["hold"][1]["error_3d_m"].get<double>(), 15.0, 0.02);

  // convert: $GPFPD → navcal CSV, the damaged line gives no row and is counted.
  const Result c = run("convert --from auto --to csv " + path("dut.txt") + " " + path("dut.csv"));
  ASSERT_EQ(c.status, 0) << c.err;
  const auto rows = read_csv(path("dut.csv"));
  EXPECT_EQ(rows.size(), truth.size() - 1);  // header + all epochs but the damaged one
  auto header = truth[0];
  header.push_back("solution");  // the $GPFPD status, kept
  EXPECT_EQ(rows[0], header);
  EXPECT_NEAR(std::stod(rows[1][8]), std::stod(truth[1][8]), 1e-3);
  EXPECT_EQ(rows[1].back(), "single");
  EXPECT_EQ(rows.back().back(), "inertial");
  EXPECT_NE(c.err.find("1 damaged"), std::string::npos) << c.err;

  // The converted record keeps what the outage analysis needs: the cut is found from it.
  const Result fromcsv = run("analyze outage --truth " + path("truth.csv") + " --terminal " + path("dut.csv") + " --at 10,30 --json");
  ASSERT_EQ(fromcsv.status, 0) << fromcsv.err;
  EXPECT_TRUE(fromcsv.j()["cut_detected"].get<bool>());
  EXPECT_NEAR(fromcsv.j()["cut_tow_s"].get<double>(), cut, 1e-6);
  EXPECT_NEAR(fromcsv.j()["hold"][1]["error_3d_m"].get<double>(), 15.0, 0.02);
}

// Guards --gpfpd-status: a terminal that documents inertial-only as nibble 7 (the
// default map reads 7 as unknown) has its cut found once the map says so; a bad
// entry is refused with exit 2.
TEST_F(CliNav, GpfpdStatusMapFromTheCommandLine) {
  const double cut = 100050.0;
  std::string rec;
  for (std::size_t i = 1; i < truth.size(); ++i) {
    const double tow = std::stod(truth[i][1]);
    rec += gpfpd(truth[i], tow > cut ? 0.5 * (tow - cut) : 0.0, tow >= cut ? "17" : "14");
  }
  write("dut.txt", rec);
  const std::string base = "analyze outage --truth " + path("truth.csv") + " --terminal " + path("dut.txt") + " --at 10 --json";
  const Result plain = run(base);
  EXPECT_EQ(plain.status, 2);
  EXPECT_NE(plain.err.find("cut"), std::string::npos) << plain.err;
  const Result mapped = run(base + " --gpfpd-status 7=inertial");
  ASSERT_EQ(mapped.status, 0) << mapped.err;
  EXPECT_NEAR(mapped.j()["cut_tow_s"].get<double>(), cut, 1e-6);
  EXPECT_NEAR(mapped.j()["hold"][0]["error_3d_m"].get<double>(), 5.0, 0.02);
  for (const char* bad : {"7=inert", "g=none", "7", "17=rtk-fixed"}) {
    const Result r = run(base + " --gpfpd-status " + bad);
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_NE(r.err.find("--gpfpd-status"), std::string::npos) << r.err;
  }
}

/// The truth as an sbgCenter text export (Appendix D): GPS seconds of week only,
/// `tow_shift` added to them; roll, pitch, yaw, latitude, longitude, altitude.
std::string sbg_export(const std::vector<std::vector<std::string>>& truth, double tow_shift = 0.0) {
  std::string s = "# Exporter with the sbgCenter application\n"
                  "GPS Time (S)\tRoll\tPitch\tYaw\tLatitude\tLongitude\tAltitude MSL (m)\n";
  for (std::size_t i = 1; i < truth.size(); ++i) {
    const auto& r = truth[i];
    char line[256];
    std::snprintf(line, sizeof line, "%.3f\t%.4f\t%.4f\t%.4f\t%.9f\t%.9f\t%.3f\n", std::stod(r[1]) + tow_shift,
                  std::stod(r[10]), std::stod(r[9]), std::stod(r[8]), std::stod(r[2]), std::stod(r[3]), std::stod(r[4]));
    s += line;
  }
  return s;
}

// Guards the sbgCenter week: a road test with an sbgCenter reference (seconds of
// week, no week) and a $GPFPD terminal (week 2300) takes the week from the
// terminal and compares (this failed with "the reference … does not cover the
// terminal's span"); --sbg-week still sets it; records that no week can put over
// each other are refused naming both spans and --sbg-week.
TEST_F(CliNav, RoadSbgReferenceTakesTheWeekOfTheTerminal) {
  write("ref.txt", sbg_export(truth));
  std::string rec;
  for (std::size_t i = 1; i < truth.size(); ++i) rec += gpfpd(truth[i], 0.3, "04");
  write("dut.txt", rec);
  const std::string base = "analyze road --reference " + path("ref.txt") + " --terminal " + path("dut.txt");
  const Result r = run(base + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = r.j();
  EXPECT_EQ(j["reference_sbg_week"]["gps_week"], 2300);
  EXPECT_EQ(j["reference_sbg_week"]["from"], path("dut.txt"));
  EXPECT_EQ(j["points"], truth.size() - 1);
  EXPECT_NEAR(j["position_deviation_m"].get<double>(), 0.3, 0.01);
  EXPECT_NEAR(j["position"]["up"]["mean"].get<double>(), 0.3, 0.01);
  EXPECT_EQ(j["error_frame"], "local_level");
  EXPECT_NE(r.err.find("GPS week 2300 taken from"), std::string::npos) << r.err;

  // The other way round (an sbgCenter terminal against a navcal CSV truth), nav and outage alike.
  const Result nav = run("analyze nav --truth " + path("truth.csv") + " --terminal " + path("ref.txt") + " --json");
  ASSERT_EQ(nav.status, 0) << nav.err;
  EXPECT_EQ(nav.j()["runs"][0]["sbg_week"]["gps_week"], 2300);
  EXPECT_LT(nav.j()["runs"][0]["position"]["deviation_m"].get<double>(), 0.01);

  // --sbg-week wins: the right week compares, a wrong one does not cover the terminal.
  const Result given = run(base + " --sbg-week 2300 --json");
  ASSERT_EQ(given.status, 0) << given.err;
  EXPECT_EQ(given.j()["reference_sbg_week"]["from"], "--sbg-week");
  const Result wrong = run(base + " --sbg-week 2299 --json");
  EXPECT_EQ(wrong.status, 2);
  EXPECT_NE(wrong.err.find("does not cover"), std::string::npos) << wrong.err;

  // Seconds of week that no week puts over the terminal's span: refused, both spans named.
  write("far.txt", sbg_export(truth, 300000.0));
  const Result far = run("analyze road --reference " + path("far.txt") + " --terminal " + path("dut.txt") + " --json");
  EXPECT_EQ(far.status, 2);
  EXPECT_NE(far.err.find("far.txt"), std::string::npos) << far.err;
  EXPECT_NE(far.err.find("dut.txt"), std::string::npos) << far.err;
  EXPECT_NE(far.err.find("week 2300 TOW 100000"), std::string::npos) << far.err;
  EXPECT_NE(far.err.find("400000"), std::string::npos) << far.err;
  EXPECT_NE(far.err.find("--sbg-week"), std::string::npos) << far.err;
}

// Guards the help: --sbg-week is listed for nav, outage and road.
TEST_F(Cli, HelpListsSbgWeekForNavOutageAndRoad) {
  const Result h = run("help");
  ASSERT_EQ(h.status, 0);
  for (const char* cmd : {"navcal analyze nav ", "navcal analyze outage ", "navcal analyze road "}) {
    const std::size_t at = h.out.find(cmd);
    ASSERT_NE(at, std::string::npos) << cmd;
    const std::size_t next = h.out.find("navcal ", at + 8);
    EXPECT_NE(h.out.substr(at, next - at).find("--sbg-week"), std::string::npos) << cmd;
  }
}

// ──────────────────────────── convert ────────────────────────────

// Guards the round trip: navcal CSV → convert → the same bytes; and a record in
// another format ($GPFPD would need its checksums) is read by header detection.
TEST_F(CliNav, ConvertRoundTrip) {
  const Result r = run("convert --from auto --to csv " + path("truth.csv") + " " + path("copy.csv"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read(path("copy.csv")), read(path("truth.csv")));
  EXPECT_NE(r.err.find("0 damaged"), std::string::npos) << r.err;

  // A navigation record with positions only keeps only those columns, and a
  // damaged line gives no row and is counted.
  write("pos.csv", "gps_week,gps_tow_s,lat_deg,lon_deg,height_m\n2300,1.0,39.9,116.3,50\n2300,2.0,39.9x,116.3,50\n2300,3.0,39.9,116.3,51\n");
  const Result p = run("convert --from csv --to csv " + path("pos.csv") + " " + path("pos2.csv"));
  ASSERT_EQ(p.status, 0) << p.err;
  const auto rows = read_csv(path("pos2.csv"));
  ASSERT_EQ(rows.size(), 3u) << read(path("pos2.csv"));
  EXPECT_EQ(rows[0], (std::vector<std::string>{"gps_week", "gps_tow_s", "lat_deg", "lon_deg", "height_m"}));
  EXPECT_NE(p.err.find("1 damaged"), std::string::npos) << p.err;

  // And back through analyze: the converted copy equals the truth.
  const Result n = run("analyze nav --truth " + path("truth.csv") + " --terminal " + path("copy.csv") + " --format csv --json");
  ASSERT_EQ(n.status, 0) << n.err;
  EXPECT_NEAR(n.j()["runs"][0]["position"]["deviation_m"].get<double>(), 0.0, 1e-9);
}

// Guards the refusal of an unknown format, named or undetectable: exit 2.
TEST_F(CliNav, UnknownFormatExit2) {
  Result r = run("convert --from novatel-binary --to csv " + path("truth.csv") + " " + path("x.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("novatel-binary"), std::string::npos) << r.err;
  r = run("convert --from auto --to kml " + path("truth.csv") + " " + path("x.csv"));
  EXPECT_EQ(r.status, 2);
  write("junk.txt", "hello world\nthis is not a navigation record\n");
  r = run("convert --from auto --to csv " + path("junk.txt") + " " + path("x.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("junk.txt"), std::string::npos) << r.err;
  r = run("analyze nav --truth " + path("truth.csv") + " --terminal " + path("truth.csv") + " --format garmin");
  EXPECT_EQ(r.status, 2);
}

}  // namespace
