// The GSIM/1 emulator seen from outside: a raw TCP client for the protocol's
// error handling; the IMU output port (both formats) against the in-process
// feed and against core::synthesize_imu; GNSS fixes (rate, σ, sky model, the
// SIGNAL outage, power). The runs are driven through GsimSimulator.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/emulators/gsim_emulator.hpp"
#include "navcal/drivers/formats/gsim_imu_frame.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "navcal/drivers/gsim_simulator.hpp"

using namespace navcal;
using namespace navcal::drivers;
using namespace navcal::drivers::emulators;
using nlohmann::json;

namespace {

// A short Appendix C-like scenario: accelerate, roll, heading, pitch, cruise (120 s).
const char* kScenario = R"({
  "start": {"gps_week": 2300, "gps_tow_s": 345600.0},
  "initial": {"lat_deg": 39.9, "lon_deg": 116.3, "height_m": 50.0, "speed_mps": 0.0,
              "roll_deg": 0.0, "pitch_deg": 0.0, "heading_deg": 30.0},
  "segments": [
    {"type": "accelerate", "duration_s": 30.0, "change": 10.0},
    {"type": "roll", "duration_s": 10.0, "change": 20.0},
    {"type": "heading", "duration_s": 20.0, "change": 90.0},
    {"type": "roll", "duration_s": 10.0, "change": -20.0},
    {"type": "pitch", "duration_s": 15.0, "change": 5.0},
    {"type": "pitch", "duration_s": 15.0, "change": -5.0},
    {"type": "accelerate", "duration_s": 20.0, "change": 0.0}
  ]})";

/// Raw line client (POSIX), for what the driver would never send.
class RawClient {
 public:
  explicit RawClient(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) throw std::runtime_error("raw client: cannot connect");
  }
  ~RawClient() { ::close(fd_); }
  void send_line(const std::string& s) {
    const std::string l = s + "\n";
    ASSERT_EQ(::send(fd_, l.data(), l.size(), MSG_NOSIGNAL), static_cast<ssize_t>(l.size()));
  }
  /// Next line that is not an event (replies only); empty on timeout.
  std::string reply(int timeout_ms = 5000) {
    for (;;) {
      const std::string l = line(timeout_ms);
      if (l.empty() || l.find("\"event\"") == std::string::npos) return l;
    }
  }
  std::string line(int timeout_ms) {
    for (;;) {
      const auto nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      if (!fill(timeout_ms)) return {};
    }
  }
  /// Everything until the peer closes (or `timeout_ms` passes without data).
  std::string read_all(int timeout_ms) {
    while (fill(timeout_ms)) {
    }
    return std::move(buf_);
  }
  bool fill(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return false;
    char b[65536];
    const ssize_t n = ::recv(fd_, b, sizeof b, 0);
    if (n <= 0) return false;
    buf_.append(b, static_cast<std::size_t>(n));
    return true;
  }

 private:
  int fd_ = -1;
  std::string buf_;
};

json request(RawClient& c, const json& req) {
  c.send_line(req.dump());
  const std::string r = c.reply();
  EXPECT_FALSE(r.empty()) << "no reply to " << req.dump();
  return r.empty() ? json() : json::parse(r);
}

/// Expects an error reply whose message contains `needle`.
void expect_error(RawClient& c, const std::string& line, const std::string& needle) {
  c.send_line(line);
  const std::string r = c.reply();
  ASSERT_FALSE(r.empty()) << "no reply to " << line;
  const json j = json::parse(r);
  EXPECT_FALSE(j.at("ok").get<bool>()) << line;
  ASSERT_TRUE(j.contains("error")) << r;
  EXPECT_NE(j["error"].get<std::string>().find(needle), std::string::npos) << "error for " << line << ": " << j["error"] << " lacks '" << needle << "'";
  EXPECT_TRUE(j.contains("state")) << r;
}

struct Bench {
  explicit Bench(double speed = 500.0, int imu_port = 0) {
    clock = std::make_shared<VirtualClock>(speed, 0);
    GsimEmulatorConfig c;
    c.imu_port = imu_port;
    emu = std::make_unique<GsimEmulator>(c, clock);
  }
  GsimSimulator driver() const {
    GsimSimulatorConfig d;
    d.port = emu->port();
    d.request_timeout = std::chrono::milliseconds(10000);  // generous: a loaded 2-core machine
    return GsimSimulator(d);
  }
  std::shared_ptr<VirtualClock> clock;
  std::unique_ptr<GsimEmulator> emu;
};

/// Waits (generously) for the Ended state event.
bool wait_ended(GsimSimulator& s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < deadline) {
    while (s.next_truth(std::chrono::milliseconds(0))) {
    }
    const auto ev = s.next_event(std::chrono::milliseconds(200));
    if (ev && ev->kind == SimEvent::Kind::State && ev->state == SimState::Ended) return true;
  }
  return false;
}

}  // namespace

TEST(GsimEmulator, ProtocolErrorsNameTheProblemAndKeepTheConnection) {
  Bench b;
  b.emu->start();
  RawClient c(b.emu->port());
  expect_error(c, "this is not json", "malformed JSON");
  expect_error(c, "[1,2]", "JSON object");
  expect_error(c, R"({"cmd":"IDN"})", "\"id\"");
  expect_error(c, R"({"id":1})", "\"cmd\"");
  expect_error(c, R"({"id":2,"cmd":"SELF_DESTRUCT"})", "unknown command 'SELF_DESTRUCT'");
  expect_error(c, R"({"id":3,"cmd":"POWER","offset_db":"loud"})", "offset_db must be a number");
  expect_error(c, R"({"id":4,"cmd":"POWER","offset_db":-90})", "outside");
  expect_error(c, R"({"id":5,"cmd":"IDN","verbose":true})", "unknown field 'verbose'");
  expect_error(c, R"({"id":6,"cmd":"RUN"})", "RUN needs state armed, simulator is none");
  expect_error(c, R"({"id":7,"cmd":"ARM"})", "ARM needs state ready, simulator is none");
  // Invalid scenario: pitch reaching 90°, an unknown segment type, no segments.
  json sc = json::parse(kScenario);
  sc["segments"][4]["change"] = 95.0;
  expect_error(c, json{{"id", 8}, {"cmd", "LOAD"}, {"scenario", sc}}.dump(), "segment 4 (pitch)");
  sc = json::parse(kScenario);
  sc["segments"][1]["type"] = "yaw";
  expect_error(c, json{{"id", 9}, {"cmd", "LOAD"}, {"scenario", sc}}.dump(), "segments[1].type");
  expect_error(c, R"({"id":10,"cmd":"LOAD","scenario":"file.json"})", "scenario must be a JSON object");
  // IMU: a rate the line cannot carry, a baud out of range, mountings that are no rotation.
  expect_error(c, R"({"id":11,"cmd":"IMU_CONFIG","rate_hz":2000,"format":"binary","baud":115200})", "115200 baud carries at most 151 binary frames/s");
  expect_error(c, R"({"id":12,"cmd":"IMU_CONFIG","rate_hz":200,"baud":1000000})", "baud 1000000 is outside 9600…921600");
  expect_error(c, R"({"id":13,"cmd":"IMU_CONFIG","mounting":[[1,0,0],[0,1,0],[0,0,-1]]})", "determinant -1");
  expect_error(c, R"({"id":14,"cmd":"IMU_CONFIG","mounting":[[1,0.1,0],[0,1,0],[0,0,1]]})", "not orthonormal");
  expect_error(c, R"({"id":15,"cmd":"IMU_CONFIG","mounting":[[1,0,0],[0,1,0]]})", "3 rows of 3 numbers");
  expect_error(c, R"({"id":16,"cmd":"IMU_CONFIG","format":"csv"})", "format 'csv'");
  expect_error(c, R"({"id":17,"cmd":"IMU_CONFIG","error_model":{"gyro":{"bias_dhp":[1,2,3]}}})", "gyro.bias_dhp");
  expect_error(c, R"({"id":18,"cmd":"IMU_CONFIG","sync_delay_us":5000})", "sync_delay_us 5000 is outside");
  expect_error(c, R"({"id":19,"cmd":"GNSS_CONFIG","rate_hz":3})", "must divide");
  expect_error(c, R"({"id":20,"cmd":"GNSS_CONFIG","grade":"ppp"})", "grade 'ppp'");
  expect_error(c, R"({"id":21,"cmd":"SIGNAL","satellite":"X99","on":false})", "not a satellite id");
  expect_error(c, R"({"id":22,"cmd":"SIGNAL","system":"GPS"})", "on (true or false) is missing");
  expect_error(c, R"({"id":23,"cmd":"SUBSCRIBE","truth":1})", "truth must be true or false");
  // A request line over the cap is refused and the connection is still usable.
  c.send_line(std::string(1100000, 'x'));
  const json over = json::parse(c.reply());
  EXPECT_FALSE(over["ok"].get<bool>());
  // Still the same connection, still answering, nothing changed.
  const json idn = request(c, {{"id", "last"}, {"cmd", "IDN"}});
  EXPECT_TRUE(idn["ok"].get<bool>());
  EXPECT_EQ(idn["id"], "last");
  EXPECT_EQ(idn["state"], "none");
  EXPECT_NE(idn["data"]["idn"].get<std::string>().find("GSIM"), std::string::npos);
  // A good IMU_CONFIG is taken as given.
  const json ok = request(c, json::parse(R"({"id":30,"cmd":"IMU_CONFIG","rate_hz":400,"format":"binary","baud":460800,
                                            "mounting":[[0,-1,0],[1,0,0],[0,0,1]],"sync_delay_us":-250})"));
  EXPECT_TRUE(ok["ok"].get<bool>()) << ok.dump();
  EXPECT_EQ(b.emu->imu_config().rate_hz, 400.0);
  EXPECT_EQ(b.emu->imu_config().format, SimImuFormat::Binary);
  EXPECT_DOUBLE_EQ(b.emu->imu_config().sync_delay_s, -250e-6);
  EXPECT_EQ(b.emu->imu_config().C_b_s(0, 1), -1.0);
  EXPECT_GE(b.emu->counters().errors, 25u);
}

namespace {

struct ImuRun {
  std::vector<core::ImuIncrement> feed;
  std::string stream;
  std::vector<GnssObservation> fixes;
};

/// An error model whose values survive the driver's JSON to the simulator bit
/// for bit, so the simulated IMU can be compared with core's exactly.
core::ImuErrorModel wire_exact_model() {
  core::ImuErrorModel m;
  m.gyro.bias_radps = Eigen::Vector3d(core::dph_to_radps(1.0), core::dph_to_radps(-2.0), core::dph_to_radps(0.5));
  m.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(0.05);
  m.accel.bias_mps2 = Eigen::Vector3d(1e-3, -2e-3, 5e-4);
  return m;
}

ImuRun run_with_imu(SimImuConfig imu, double speed, const std::string& scenario = kScenario) {
  Bench b(speed);
  ImuRun out;
  std::mutex m;
  SimulatorFeed feed;
  feed.imu = [&](const core::ImuIncrement& inc) {
    std::lock_guard lk(m);
    out.feed.push_back(inc);
  };
  feed.gnss = [&](const GnssObservation& o) {
    std::lock_guard lk(m);
    out.fixes.push_back(o);
  };
  b.emu->set_feed(feed);
  b.emu->start();
  RawClient imu_port(b.emu->imu_port());
  GsimSimulator s = b.driver();
  s.connect();
  s.load(scenario);
  s.configure_imu(imu);
  s.arm();
  s.run();
  EXPECT_TRUE(wait_ended(s));
  out.stream = imu_port.read_all(1500);  // the rest of the line, until it stays quiet
  b.emu->stop();
  return out;
}

}  // namespace

TEST(GsimEmulator, BinaryImuPortCarriesExactlyTheFeedsIncrements) {
  SimImuConfig imu;
  imu.format = SimImuFormat::Binary;
  imu.rate_hz = 400;
  imu.model = wire_exact_model();
  imu.seed = 99;
  imu.sync_delay_s = 200e-6;
  const ImuRun r = run_with_imu(imu, 500.0);
  const core::Scenario sc = formats::scenario_from_json(kScenario, "test");
  ASSERT_EQ(r.feed.size(), core::truth_epoch_count(sc, 400.0) - 1);
  formats::GsimImuFrameDecoder dec;
  std::vector<core::ImuIncrement> wire;
  dec.push(r.stream, [&](const formats::GsimImuFrameDecoder::Frame& f) { wire.push_back(f.increment); });
  EXPECT_EQ(dec.crc_errors(), 0u);
  EXPECT_EQ(dec.garbage_bytes(), 0u);
  EXPECT_EQ(dec.sequence_gaps(), 0u);
  ASSERT_EQ(wire.size(), r.feed.size());
  for (std::size_t i = 0; i < wire.size(); ++i) {
    ASSERT_EQ(wire[i].t, r.feed[i].t) << i;
    ASSERT_EQ(wire[i].dtheta_rad, r.feed[i].dtheta_rad) << i;
    ASSERT_EQ(wire[i].dv_mps, r.feed[i].dv_mps) << i;
  }
  // Time tags: the 400 Hz grid from the scenario start, shifted by the sync delay.
  EXPECT_EQ(r.feed.front().t, sc.start + 2'500'000 + 200'000);
  EXPECT_EQ(r.feed.back().t, sc.start + 120'000'000'000LL + 200'000);
  // The same model and seed through core gives the same stream.
  const auto ref = core::synthesize_imu(sc, 400.0, imu.model, imu.seed);
  ASSERT_EQ(ref.size(), r.feed.size());
  for (std::size_t i = 0; i < ref.size(); i += 97) {
    EXPECT_EQ(ref[i].dtheta_rad, r.feed[i].dtheta_rad) << i;
    EXPECT_EQ(ref[i].dv_mps, r.feed[i].dv_mps) << i;
  }
}

// Guards the epochs an IMU at the truth's rate shares with the truth (the
// trajectory generated once for both): with a sync delay or none, its
// increments are still exactly core::synthesize_imu's, on the grid shifted by
// the delay, and the truth stream beside it is the generator's (checked in
// test_gsim_simulator.cpp).
TEST(GsimEmulator, AnImuAtTheTruthsRateIsExactlyCoresStreamWhateverItsSyncDelay) {
  const core::Scenario sc = formats::scenario_from_json(kScenario, "test");
  for (const double delay_s : {0.0, 700e-6}) {
    SimImuConfig imu;
    imu.format = SimImuFormat::Binary;
    imu.rate_hz = 200;
    imu.model = wire_exact_model();
    imu.seed = 5;
    imu.sync_delay_s = delay_s;
    const ImuRun r = run_with_imu(imu, 500.0);
    const auto ref = core::synthesize_imu(sc, 200.0, imu.model, imu.seed);
    ASSERT_EQ(r.feed.size(), ref.size()) << "delay " << delay_s;
    const auto delay_ns = std::llround(delay_s * 1e9);
    for (std::size_t i = 0; i < ref.size(); ++i) {
      ASSERT_EQ(r.feed[i].t, ref[i].t + delay_ns) << "delay " << delay_s << ", increment " << i;
      ASSERT_EQ(r.feed[i].dtheta_rad, ref[i].dtheta_rad) << "delay " << delay_s << ", increment " << i;
      ASSERT_EQ(r.feed[i].dv_mps, ref[i].dv_mps) << "delay " << delay_s << ", increment " << i;
    }
  }
}

TEST(GsimEmulator, GtimuImuPortWithZeroErrorsCarriesTheIdealIncrementsAndTheMounting) {
  SimImuConfig imu;  // zero error model, $GTIMU at 200 Hz
  // Sensor mounted turned 90° about body z: x_s = −y_b … (a rotation)
  imu.C_b_s << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  const ImuRun r = run_with_imu(imu, 500.0);
  const core::Scenario sc = formats::scenario_from_json(kScenario, "test");
  const auto ideal = core::synthesize_imu(sc, 200.0, core::ImuErrorModel{}, 1);
  ASSERT_EQ(r.feed.size(), ideal.size());
  for (std::size_t i = 0; i < ideal.size(); ++i) {
    ASSERT_EQ(r.feed[i].t, ideal[i].t);
    ASSERT_LT((r.feed[i].dtheta_rad - imu.C_b_s * ideal[i].dtheta_rad).norm(), 1e-15) << i;
    ASSERT_LT((r.feed[i].dv_mps - imu.C_b_s * ideal[i].dv_mps).norm(), 1e-13) << i;
  }
  formats::LineFramer framer;
  std::vector<core::ImuSample> wire;
  std::size_t bad = 0;
  framer.push(r.stream, [&](std::string_view line) {
    const auto p = formats::parse_gtimu(line);
    if (p.sample) wire.push_back(*p.sample);
    else ++bad;
  });
  EXPECT_EQ(bad, 0u);
  ASSERT_EQ(wire.size(), r.feed.size());
  for (std::size_t i = 0; i < wire.size(); ++i) {
    ASSERT_EQ(wire[i].device_time_ns, r.feed[i].t) << i;  // whole ms on the 200 Hz grid
    const core::ImuSample s = core::to_imu_sample(r.feed[i]);
    // $GTIMU's 4 decimals: 0.00005 °/s and 0.00005 g.
    ASSERT_LE((wire[i].gyro_radps - s.gyro_radps).cwiseAbs().maxCoeff(), core::dps_to_radps(0.5e-4) + 1e-12) << i;
    ASSERT_LE((wire[i].accel_mps2 - s.accel_mps2).cwiseAbs().maxCoeff(), 0.5e-4 * core::kStandardGravity_mps2 + 1e-12) << i;
  }
}

TEST(GsimEmulator, GnssFixesHaveTheConfiguredRateSigmaAndSkyAndStopDuringAnOutage) {
  // 40x: the 20 s outage is half a second of wall time, long against the latency
  // of a command on a loaded machine.
  Bench b(40.0);
  std::vector<GnssObservation> fixes;
  std::mutex m;
  SimulatorFeed feed;
  feed.gnss = [&](const GnssObservation& o) {
    std::lock_guard lk(m);
    fixes.push_back(o);
  };
  b.emu->set_feed(feed);
  b.emu->start();
  GsimSimulator s = b.driver();
  s.connect();
  s.load(kScenario);
  SimGnssConfig g;
  g.rate_hz = 10;
  g.grade = SimGnssGrade::Dgnss;
  g.seed = 5;
  s.configure_gnss(g);
  s.arm();
  const core::Scenario sc = formats::scenario_from_json(kScenario, "test");
  s.run();
  // The outage: all signals off from 60 s to 80 s of scenario time (by the simulator's clock).
  const auto wait_until = [&](double t_s) {
    while (core::seconds_between(sc.start, s.time()) < t_s) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  };
  wait_until(60.0);
  // The commands take effect somewhere between the times read before and after them.
  const core::GpsTimeNs off_before = s.time();
  s.set_signal("ALL", false);
  const core::GpsTimeNs off_after = s.time();
  const SimStatus during = s.status();
  EXPECT_EQ(during.satellites, 0);
  EXPECT_FALSE(during.gps_on || during.bds_on || during.glonass_on || during.galileo_on);
  wait_until(80.0);
  const core::GpsTimeNs on_before = s.time();
  s.set_signal("ALL", true);
  const core::GpsTimeNs on_after = s.time();
  ASSERT_TRUE(wait_ended(s));
  b.emu->stop();

  ASSERT_GT(core::seconds_between(off_after, on_before), 15.0);
  const auto truth = core::generate_truth(sc, 200.0);
  std::vector<double> e, n, u, ve;
  core::GpsTimeNs prev = 0;
  std::size_t in_outage = 0;
  for (const auto& o : fixes) {
    EXPECT_EQ((o.fix.t - sc.start) % 100'000'000, 0) << "fix off the 10 Hz grid";
    if (prev != 0) {
      EXPECT_GT(o.fix.t, prev);
    }
    prev = o.fix.t;
    if (o.fix.t > off_after && o.fix.t < on_before) ++in_outage;
    EXPECT_EQ(o.satellites, 34);  // every system on: 9 + 10 + 7 + 8
    EXPECT_NEAR(o.pdop, 2.0 * std::sqrt(8.0 / 34.0), 1e-12);
    EXPECT_EQ(o.fix.solution, core::NavSolution::Dgnss);
    EXPECT_DOUBLE_EQ(o.fix.sigma_enu_m.x(), 0.5);
    EXPECT_DOUBLE_EQ(o.fix.sigma_enu_m.z(), 0.8);
    const auto& tr = truth[static_cast<std::size_t>((o.fix.t - sc.start) / 5'000'000)];
    ASSERT_EQ(tr.t, o.fix.t);
    const auto radii = core::radii_of_curvature(tr.lat_rad);
    e.push_back((o.fix.lon_rad - tr.lon_rad) * (radii.prime_vertical_m + tr.height_m) * std::cos(tr.lat_rad));
    n.push_back((o.fix.lat_rad - tr.lat_rad) * (radii.meridian_m + tr.height_m));
    u.push_back(o.fix.height_m - tr.height_m);
    ve.push_back(o.fix.v_enu_mps.x() - tr.v_enu_mps.x());
  }
  EXPECT_EQ(in_outage, 0u);
  // Fixes before and after the outage: the whole run but the gap, at 10 Hz. The
  // gap lies between the shortest and the longest the command times allow (a
  // loaded machine delays a command by some virtual seconds at high speed).
  const double gap_min_s = core::seconds_between(off_after, on_before);
  const double gap_max_s = core::seconds_between(off_before, on_after);
  EXPECT_GT(fixes.size(), static_cast<std::size_t>((120.0 - gap_max_s - 2.0) * 10.0));
  EXPECT_LT(fixes.size(), static_cast<std::size_t>((120.0 - gap_min_s + 2.0) * 10.0) + 1);
  EXPECT_GT(fixes.back().fix.t, on_before);
  const auto rms = [](const std::vector<double>& v) {
    double s2 = 0;
    for (double x : v) s2 += x * x;
    return std::sqrt(s2 / static_cast<double>(v.size()));
  };
  // ~1000 white fixes: the sample σ is within ±10 % of the truth σ with a wide margin (±4.5 σ of its spread).
  EXPECT_NEAR(rms(e), 0.5, 0.05);
  EXPECT_NEAR(rms(n), 0.5, 0.05);
  EXPECT_NEAR(rms(u), 0.8, 0.08);
  EXPECT_NEAR(rms(ve), 0.05, 0.005);
}

TEST(GsimEmulator, SatellitesSystemsAndPowerFollowTheSkyModel) {
  Bench b;
  b.emu->start();
  GsimSimulator s = b.driver();
  s.connect();
  EXPECT_EQ(s.status().satellites, 34);
  s.set_signal("GLONASS", false);
  s.set_signal("G05", false);
  SimStatus st = s.status();
  EXPECT_FALSE(st.glonass_on);
  EXPECT_EQ(st.satellites_off, 1);
  EXPECT_EQ(st.satellites, 34 - 7 - 1);
  EXPECT_NEAR(st.pdop, 2.0 * std::sqrt(8.0 / 26.0), 1e-12);
  s.set_signal("G05", true);
  s.set_signal("BDS", false);
  s.set_signal("GALILEO", false);
  EXPECT_EQ(s.status().satellites, 9);
  s.set_power(-16.0);  // below the tracking threshold
  EXPECT_EQ(s.status().satellites, 0);
  EXPECT_TRUE(std::isnan(s.status().pdop));
  s.set_power(-3.0);
  EXPECT_EQ(s.status().satellites, 9);
  EXPECT_DOUBLE_EQ(s.status().power_offset_db, -3.0);
  // LOAD resets the RF to its nominal state.
  s.load(kScenario);
  st = s.status();
  EXPECT_EQ(st.satellites, 34);
  EXPECT_EQ(st.power_offset_db, 0.0);
  EXPECT_EQ(st.state, SimState::Ready);
  EXPECT_DOUBLE_EQ(st.scenario_duration_s, 120.0);
}

// A client that reads slower than the clock produces is not outrun: the
// producer waits for it (back-pressure), so the scenario time it reports stays
// with what the client has seen instead of running off with the clock, the
// client keeps its connection (instead of being dropped at its backlog
// limit), and every truth epoch arrives in order. Without it, at 4000× for
// three seconds the clock would be 12000 s in while the reader has taken a
// small part of that.
TEST(GsimEmulator, ASlowReaderHoldsTheProducerBackInsteadOfBeingOutrun) {
  Bench b(4000.0, -1);
  b.emu->start();
  RawClient c(b.emu->port());
  const json sub = request(c, {{"id", 1}, {"cmd", "SUBSCRIBE"}, {"truth", true}});
  ASSERT_TRUE(sub.value("ok", false)) << sub.dump();
  const json scenario = json::parse(R"({"start": {"gps_week": 2300, "gps_tow_s": 345600.0},
      "initial": {"lat_deg": 39.9, "lon_deg": 116.3, "height_m": 50.0, "speed_mps": 10.0},
      "segments": [{"type": "accelerate", "duration_s": 20000.0, "change": 0.0}]})");
  ASSERT_TRUE(request(c, {{"id", 2}, {"cmd", "LOAD"}, {"scenario", scenario}}).value("ok", false));
  ASSERT_TRUE(request(c, {{"id", 3}, {"cmd", "ARM"}}).value("ok", false));
  const auto wall0 = std::chrono::steady_clock::now();
  const json run = request(c, {{"id", 4}, {"cmd", "RUN"}});
  ASSERT_TRUE(run.value("ok", false)) << run.dump();
  const std::int64_t start = run["data"]["start_ns"];
  // Read about 40 lines a millisecond (8 000 scenario seconds' worth of truth
  // in 3 s would need 530 a millisecond) for three seconds.
  std::int64_t last_t = 0, count = 0;
  bool in_order = true;
  while (std::chrono::steady_clock::now() - wall0 < std::chrono::seconds(3)) {
    for (int k = 0; k < 40; ++k) {
      const std::string l = c.line(5000);
      ASSERT_FALSE(l.empty()) << "the slow reader lost its connection after " << count << " epochs";
      if (l.find("\"truth\"") == std::string::npos) continue;
      const std::int64_t t = json::parse(l)["t_ns"];
      in_order = in_order && t == (count == 0 ? t : last_t + 5'000'000);
      last_t = t;
      ++count;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const double clock_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count() * 4000.0;
  c.send_line(json{{"id", 5}, {"cmd", "GET_TIME"}}.dump());
  std::string reply;
  for (;;) {
    const std::string l = c.line(10000);
    ASSERT_FALSE(l.empty()) << "no reply to GET_TIME";
    if (l.find("\"truth\"") != std::string::npos) {
      const std::int64_t t = json::parse(l)["t_ns"];
      in_order = in_order && t == last_t + 5'000'000;
      last_t = t;
      ++count;
      continue;
    }
    if (l.find("\"id\":5") != std::string::npos) {
      reply = l;
      break;
    }
  }
  EXPECT_TRUE(in_order) << "every epoch once, in order, at 200 Hz";
  const double seen_s = (last_t - start) * 1e-9;
  const double reported_s = (json::parse(reply)["data"]["t_ns"].get<std::int64_t>() - start) * 1e-9;
  EXPECT_GT(seen_s, 10.0);
  EXPECT_GE(reported_s, seen_s) << "the time reported is at least what the reader has seen";
  EXPECT_LT(reported_s, seen_s + 400.0) << "held back with the reader, not with the clock at " << clock_s << " s";
  EXPECT_LT(seen_s, clock_s / 2) << "the reader was slower than the clock, as intended";
  EXPECT_EQ(b.emu->counters().slow_clients_dropped, 0u);
  request(c, {{"id", 6}, {"cmd", "STOP"}});
}
