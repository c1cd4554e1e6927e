// The virtual terminal as a GNSS/INS terminal: its own full IMU model, the
// navigation filter on the external (simulator) IMU with GNSS fixes, $GPFPD and
// #INSPVAXA output, and the SDK control server. Fed directly from core (truth +
// increments from core::synthesize_imu, fixes from truth + seeded noise); output
// read over loopback with plain sockets and the existing parsers.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <ostream>
#include <optional>
#include <string>
#include <vector>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/random.hpp"
#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/emulators/terminal_sdk.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/formats/novatel.hpp"
#include "navcal/drivers/formats/time_tags.hpp"

using namespace navcal;
using namespace std::chrono_literals;
using drivers::emulators::GnssObservation;
using drivers::emulators::PlateMotion;
using drivers::emulators::TerminalImuSource;
using drivers::emulators::TerminalNavMode;
using drivers::emulators::TerminalNavOutput;
using drivers::emulators::TerminalOutputFormat;
using drivers::emulators::VirtualTerminal;
using drivers::emulators::VirtualTerminalConfig;
namespace fmts = drivers::formats;

namespace {

constexpr double kLatDeg = 39.9, kLonDeg = 116.3, kHeight = 50.0;
const core::GpsTimeNs kStart = core::gps_time_from_week_tow(2300, 100000.0);

// A TCP client on loopback reading "\r\n" lines (POSIX: no Boost.Asio in tests).
class LineClient {
 public:
  explicit LineClient(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(fd_);
      fd_ = -1;
    }
  }
  ~LineClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  LineClient(const LineClient&) = delete;
  LineClient& operator=(const LineClient&) = delete;
  bool ok() const { return fd_ >= 0; }

  void send(const std::string& s) {
    std::size_t off = 0;
    while (off < s.size()) {
      const ssize_t n = ::send(fd_, s.data() + off, s.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;
      off += static_cast<std::size_t>(n);
    }
  }

  /// The next line without its terminator, or nullopt after `timeout` without one.
  std::optional<std::string> line(std::chrono::milliseconds timeout = 10s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (true) {
      const auto nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        if (!l.empty() && l.back() == '\r') l.pop_back();
        return l;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
      char chunk[8192];
      const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
      if (n <= 0) return std::nullopt;
      buf_.append(chunk, static_cast<std::size_t>(n));
    }
  }

 private:
  int fd_ = -1;
  std::string buf_;
};

// One SDK request and its reply.
std::string sdk(LineClient& c, const std::string& body) {
  c.send(fmts::nmea_frame(body));
  return c.line().value_or("(no reply)");
}

// The reply's body after checking its checksum ("NCSDK,OK,IDN,…").
std::string body_of(const std::string& reply) {
  const auto ck = fmts::check_nmea(reply);
  EXPECT_EQ(ck.error, fmts::ParseError::None) << reply;
  return std::string(ck.body);
}

core::ImuErrorModel tactical_truth_imu() {
  core::ImuErrorModel m;
  m.gyro.bias_radps = {core::dph_to_radps(1.0), core::dph_to_radps(-0.8), core::dph_to_radps(1.2)};
  m.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(0.1);
  constexpr double mg = 1e-3 * core::kStandardGravity_mps2;
  m.accel.bias_mps2 = {0.3 * mg, -0.2 * mg, 0.4 * mg};
  m.accel.vrw_mpspsqrts = 0.03 / 60.0;
  return m;
}

core::Scenario scenario(std::vector<core::Segment> segments, double heading_deg = 30.0) {
  core::Scenario s;
  s.start = kStart;
  s.initial.lat_rad = core::deg_to_rad(kLatDeg);
  s.initial.lon_rad = core::deg_to_rad(kLonDeg);
  s.initial.height_m = kHeight;
  s.initial.heading_rad = core::deg_to_rad(heading_deg);
  s.segments = std::move(segments);
  return s;
}

core::Segment seg(core::SegmentType t, double duration_s, double change) { return {t, duration_s, change}; }
core::Segment hold(double s) { return seg(core::SegmentType::Accelerate, s, 0.0); }
core::Segment accel(double s, double dv) { return seg(core::SegmentType::Accelerate, s, dv); }
core::Segment turn(double s, double deg) { return seg(core::SegmentType::Heading, s, core::deg_to_rad(deg)); }

// A DGNSS-grade (or RTK-grade) fix of the truth with seeded noise.
struct FixMaker {
  core::NormalStream n{99};
  double sigma_h = 0.3, sigma_v = 0.6, sigma_vel = 0.05;
  core::NavSolution solution = core::NavSolution::Dgnss;
  Eigen::Vector3d lever_arm_b_m = Eigen::Vector3d::Zero();  ///< IMU → antenna, body frame

  GnssObservation make(const core::TruthEpoch& e) {
    GnssObservation o;
    auto& f = o.fix;
    f.t = e.t;
    const auto r = core::radii_of_curvature(e.lat_rad);
    // The antenna: IMU position + C_b_n·l_b; velocity + C_b_n·(ω_ib×l_b) − ω_ie×(C_b_n·l_b).
    const Eigen::Matrix3d C = core::C_b_n_from_euler({e.heading_rad, e.pitch_rad, e.roll_rad});
    const Eigen::Vector3d l_n = C * lever_arm_b_m;
    const Eigen::Vector3d v_ant =
        e.v_enu_mps + C * e.omega_ib_b_radps.cross(lever_arm_b_m) - core::earth_rate_enu_radps(e.lat_rad).cross(l_n);
    const double dE = sigma_h * n() + l_n.x(), dN = sigma_h * n() + l_n.y(), dU = sigma_v * n() + l_n.z();
    f.lat_rad = e.lat_rad + dN / (r.meridian_m + e.height_m);
    f.lon_rad = e.lon_rad + dE / ((r.prime_vertical_m + e.height_m) * std::cos(e.lat_rad));
    f.height_m = e.height_m + dU;
    f.sigma_enu_m = {sigma_h, sigma_h, sigma_v};
    f.has_velocity = true;
    f.v_enu_mps = v_ant + sigma_vel * Eigen::Vector3d(n(), n(), n());
    f.sigma_v_enu_mps = Eigen::Vector3d::Constant(sigma_vel);
    f.solution = solution;
    o.satellites = 14;
    o.pdop = 1.4;
    return o;
  }
};

// Horizontal distance between two positions [m].
double horizontal_error_m(double lat1, double lon1, double lat2, double lon2) {
  const auto r = core::radii_of_curvature(lat2);
  return std::hypot((lat1 - lat2) * r.meridian_m, core::wrap_pi(lon1 - lon2) * r.prime_vertical_m * std::cos(lat2));
}

VirtualTerminalConfig nav_config(TerminalOutputFormat f, double rate_hz) {
  VirtualTerminalConfig c;
  c.output_format = f;
  c.output_rate_hz = rate_hz;
  c.imu_source = TerminalImuSource::External;
  c.latitude_rad = core::deg_to_rad(kLatDeg);
  c.longitude_rad = core::deg_to_rad(kLonDeg);
  c.height_m = kHeight;
  return c;
}

bool is_multiple(core::GpsTimeNs t, std::int64_t period_ns) { return t % period_ns == 0; }

}  // namespace

// ───────────── the drift through a GNSS outage follows from the IMU grade ─────────────
//
// The physics. During an outage the tilt error ψ of the platform random-walks
// with the gyro's angle random walk N (ψ(t) = N·W(t)); the horizontal position
// error it causes, p(t) = g·∫₀ᵗ (t−s)·ψ(s) ds, has the 1σ g·N·√(t⁵/20) per
// horizontal axis (1.78 m after 60 s for N = 0.1 °/√h). No filter can do better
// than that: it is the noise of the IMU after the last fix. On top of it come the
// tilt and bias errors the filter is left with at the cut (with ARW 0.1 °/√h and
// DGNSS velocity of 0.05 m/s the tilt is known to about 1e-4 rad, another ~2 m
// per axis after 60 s), the heading error times the distance travelled, and the
// residual gyro bias (g·ε·t³/6). The filter's own covariance carries all of these.
//
// So the test, for two grades, over several seeds of the IMU and fix noise:
//   - the filter's 1σ per horizontal axis at cut + t is at least the ARW term;
//   - the drift the terminal really shows agrees with that 1σ: Σ|d|²/Σσ² is
//     within the 99.9 % chi-square interval for 2·seeds degrees of freedom;
//   - the status follows the GNSS (aided, inertial-only from 1 s after the
//     cut, aided again after it);
// and for the grade whose drift §5.7 puts at about a metre (RTK H ≤ 1.2 m after
// 60 s), the RMS horizontal drift is at most 1.2 m (over the 16 seeds of an
// optimised build; 4 in Debug are too few for it). With the tactical grade of
// the virtual station (gyro bias 1 °/h, ARW 0.1 °/√h) the 60-s drift is about
// 4 m RMS horizontally (about 3 m per axis, against §5.7's DGNSS H ≤ 3.0 m): the
// ARW alone makes 2.5 m of it, which is why a metre takes an ARW of about
// 0.02 °/√h.

namespace {

#if defined(__OPTIMIZE__)
constexpr int kOutageSeeds = 16;
#else
constexpr int kOutageSeeds = 4;  // the unoptimised filter: fewer runs, the checks that hold for 4
#endif

struct ImuGrade {
  const char* name;
  double arw_dpsh;                 ///< truth and filter grade
  double sigma_h_m, sigma_v_m, sigma_vel_mps;
  core::NavSolution solution;
};

void PrintTo(const ImuGrade& g, std::ostream* os) { *os << g.name; }

/// The truth IMU: the tactical biases and VRW of tactical_truth_imu(), the grade's ARW.
core::ImuErrorModel truth_imu(const ImuGrade& g) {
  core::ImuErrorModel m = tactical_truth_imu();
  m.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(g.arw_dpsh);
  return m;
}

/// Turns and accelerations every 20–40 s (the biases and the tilt become
/// observable), then a straight cruise at 15 m/s; the cut comes 30 s into it.
core::Scenario outage_scenario(double outage_s) {
  return scenario({hold(10), accel(10, 10), turn(30, 90), hold(20), turn(30, -120), accel(20, 5), turn(20, 60), hold(20),
                   turn(20, -45), hold(20), turn(20, 90), hold(20), turn(20, -60), hold(20), turn(10, 30), hold(40 + outage_s)},
                  45.0);
}
constexpr double kOutageCut_s = 310.0;  // 30 s after the last turn

/// The horizontal error and the filter's 1σ (east, north) at one time after the cut.
struct DriftSample {
  Eigen::Vector2d error_en_m = Eigen::Vector2d::Zero();
  Eigen::Vector2d sigma_en_m = Eigen::Vector2d::Zero();
  double error_up_m = 0.0, sigma_up_m = 0.0;
};

/// One run: the terminal on the grade's IMU and fixes (seeded), GNSS cut at
/// kOutageCut_s for outage_s, the drift at each of `at_s` after the cut; the
/// terminal's outage height hold at its default unless given.
std::vector<DriftSample> outage_run(const ImuGrade& g, std::uint64_t seed, double outage_s, const std::vector<double>& at_s,
                                    std::optional<double> height_hold_sigma_m = std::nullopt) {
  VirtualTerminalConfig cfg = nav_config(TerminalOutputFormat::Gpfpd, 10.0);
  cfg.nav.filter_imu.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(g.arw_dpsh);
  if (height_hold_sigma_m) cfg.nav.height_hold_sigma_m = *height_hold_sigma_m;
  VirtualTerminal vt(cfg);
  const core::GpsTimeNs t_cut = kStart + static_cast<core::GpsTimeNs>(kOutageCut_s * 1e9);
  const core::GpsTimeNs t_back = t_cut + static_cast<core::GpsTimeNs>(outage_s * 1e9);
  std::map<core::GpsTimeNs, TerminalNavOutput> outs;
  const TerminalNavMode aided_mode = g.solution == core::NavSolution::RtkFixed ? TerminalNavMode::Rtk : TerminalNavMode::Gnss;
  vt.set_nav_output_observer([&](const TerminalNavOutput& o) {
    const double since_start = static_cast<double>(o.epoch.t - kStart) * 1e-9;
    if (o.epoch.t < t_cut && since_start > 60.0) {
      EXPECT_EQ(o.mode, aided_mode) << g.name << " seed " << seed << " at " << since_start << " s";
    } else if (o.epoch.t > t_cut + 1'100'000'000 && o.epoch.t <= t_back) {
      EXPECT_EQ(o.mode, TerminalNavMode::Inertial) << g.name << " seed " << seed << " at " << since_start << " s";
      EXPECT_EQ(o.epoch.solution, core::NavSolution::InertialOnly);
    } else if (o.epoch.t > t_back + 500'000'000) {
      EXPECT_EQ(o.mode, aided_mode) << g.name << " seed " << seed << " at " << since_start << " s";
    }
    for (double a : at_s)
      if (o.epoch.t == t_cut + static_cast<core::GpsTimeNs>(a * 1e9)) outs[o.epoch.t] = o;
  });
  const auto feed = vt.feed();
  FixMaker fixes;
  fixes.n = core::NormalStream(7000 + seed);
  fixes.sigma_h = g.sigma_h_m;
  fixes.sigma_v = g.sigma_v_m;
  fixes.sigma_vel = g.sigma_vel_mps;
  fixes.solution = g.solution;
  std::map<core::GpsTimeNs, core::TruthEpoch> truth;
  core::synthesize_imu(outage_scenario(outage_s), 200.0, truth_imu(g), seed, [&](const core::TruthEpoch& e, const core::ImuIncrement* inc) {
    if (!inc) return;
    feed.imu(*inc);
    if (!is_multiple(e.t, 100'000'000)) return;
    for (double a : at_s)
      if (e.t == t_cut + static_cast<core::GpsTimeNs>(a * 1e9)) truth[e.t] = e;
    if (e.t < t_cut || e.t > t_back) feed.gnss(fixes.make(e));
  });
  std::vector<DriftSample> r;
  for (double a : at_s) {
    const core::GpsTimeNs t = t_cut + static_cast<core::GpsTimeNs>(a * 1e9);
    if (!outs.count(t) || !truth.count(t)) {
      ADD_FAILURE() << g.name << " seed " << seed << ": no output or truth at cut + " << a << " s";
      return {};
    }
    const auto& o = outs.at(t);
    const auto& tr = truth.at(t);
    const auto rc = core::radii_of_curvature(tr.lat_rad);
    DriftSample d;
    d.error_en_m = {core::wrap_pi(o.epoch.lon_rad - tr.lon_rad) * (rc.prime_vertical_m + tr.height_m) * std::cos(tr.lat_rad),
                    (o.epoch.lat_rad - tr.lat_rad) * (rc.meridian_m + tr.height_m)};
    d.sigma_en_m = o.sigma_position_enu_m.head<2>();
    d.error_up_m = o.epoch.height_m - tr.height_m;
    d.sigma_up_m = o.sigma_position_enu_m.z();
    r.push_back(d);
  }
  return r;
}

/// Chi-square quantile for k degrees of freedom at the standard normal quantile z
/// (Wilson–Hilferty; within 1 % of the exact value for k ≥ 8 at |z| ≤ 3.3).
double chi2_quantile(double k, double z) {
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}
constexpr double kZ999 = 3.2905;  // two-sided 99.9 %

/// 1σ per horizontal axis of the position error from the ARW alone, t after the cut.
double arw_floor_m(double arw_dpsh, double t_s) {
  return core::kStandardGravity_mps2 * core::dpsh_to_radpssqrt(arw_dpsh) * std::sqrt(std::pow(t_s, 5) / 20.0);
}

struct DriftSummary {
  double rms_horizontal_m = 0.0;        ///< √(mean |d_EN|²)
  double predicted_horizontal_m = 0.0;  ///< √(mean σ_E² + σ_N²)
  double min_sigma_axis_m = 0.0;        ///< the smallest per-axis 1σ seen
  double ratio = 0.0;                   ///< Σ|d|² / Σσ²
  double rms_up_m = 0.0, predicted_up_m = 0.0;
  int dof = 0;
};

DriftSummary summarise(const std::vector<DriftSample>& ds) {
  DriftSummary s;
  double e2 = 0.0, s2 = 0.0, u2 = 0.0, su2 = 0.0;
  s.min_sigma_axis_m = std::numeric_limits<double>::infinity();
  for (const auto& d : ds) {
    e2 += d.error_en_m.squaredNorm();
    s2 += d.sigma_en_m.squaredNorm();
    u2 += d.error_up_m * d.error_up_m;
    su2 += d.sigma_up_m * d.sigma_up_m;
    s.min_sigma_axis_m = std::min(s.min_sigma_axis_m, d.sigma_en_m.minCoeff());
  }
  const double n = static_cast<double>(ds.size());
  s.rms_horizontal_m = std::sqrt(e2 / n);
  s.predicted_horizontal_m = std::sqrt(s2 / n);
  s.rms_up_m = std::sqrt(u2 / n);
  s.predicted_up_m = std::sqrt(su2 / n);
  s.ratio = e2 / s2;
  s.dof = 2 * static_cast<int>(ds.size());
  return s;
}

class OutageDrift : public ::testing::TestWithParam<ImuGrade> {};

}  // namespace

TEST_P(OutageDrift, SixtySecondsFollowTheImuGradeAndTheFilterCovariance) {
  const ImuGrade& g = GetParam();
  std::vector<DriftSample> at60;
  for (int seed = 1; seed <= kOutageSeeds; ++seed) {
    const auto r = outage_run(g, static_cast<std::uint64_t>(seed), 62.0, {60.0});
    ASSERT_EQ(r.size(), 1u);
    at60.push_back(r[0]);
  }
  const DriftSummary s = summarise(at60);
  const double floor = arw_floor_m(g.arw_dpsh, 60.0);
  std::printf("[ measured ] %s: 60 s after the cut over %d seeds: horizontal drift RMS %.3f m (filter 1σ %.3f m; "
              "ARW alone %.3f m per axis, %.3f m horizontal); vertical RMS %.3f m (filter %.3f m)\n",
              g.name, kOutageSeeds, s.rms_horizontal_m, s.predicted_horizontal_m, floor, std::sqrt(2.0) * floor, s.rms_up_m,
              s.predicted_up_m);
  RecordProperty("drift_60s_rms_horizontal_m", std::to_string(s.rms_horizontal_m));
  // The covariance carries at least the ARW of the outage.
  EXPECT_GE(s.min_sigma_axis_m, floor);
  // The terminal drifts as its filter says it does.
  const double k = s.dof;
  EXPECT_GE(s.ratio * k, chi2_quantile(k, -kZ999)) << "drift " << s.rms_horizontal_m << " m, 1σ " << s.predicted_horizontal_m << " m";
  EXPECT_LE(s.ratio * k, chi2_quantile(k, kZ999)) << "drift " << s.rms_horizontal_m << " m, 1σ " << s.predicted_horizontal_m << " m";
  if (g.solution == core::NavSolution::RtkFixed && kOutageSeeds >= 16) {
    // §5.7: RTK H ≤ 1.2 m (1σ) after 60 s, i.e. about a metre. This needs the 16
    // seeds of an optimised build: over 4 the RMS has a sampling spread of ±25 %.
    EXPECT_LE(s.rms_horizontal_m, 1.2);
    EXPECT_GE(s.rms_horizontal_m, 0.3);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Grades, OutageDrift,
    ::testing::Values(
        // The tactical grade of the virtual station: gyro bias 1 °/h, ARW 0.1 °/√h,
        // accelerometer bias 0.3 mg, VRW 0.03 m/s/√h; DGNSS fixes per §5.6.
        ImuGrade{"tactical_dgnss", 0.1, 0.5, 0.8, 0.05, core::NavSolution::Dgnss},
        // The same biases with ARW 0.02 °/√h, RTK fixes per §5.6.
        ImuGrade{"low_arw_rtk", 0.02, 0.03, 0.05, 0.02, core::NavSolution::RtkFixed}),
    [](const ::testing::TestParamInfo<ImuGrade>& i) { return std::string(i.param.name); });

// The height hold: through a 600 s outage the terminal's vertical 1σ stays near
// the hold's 5 m and the height error within 3σ of it; without the hold the
// vertical channel is free and its 1σ grows past 30 m (the error with it).
TEST(OutageDriftLong, HeightHoldBoundsTheVerticalChannelThroughALongOutage) {
  const ImuGrade g{"tactical_dgnss", 0.1, 0.5, 0.8, 0.05, core::NavSolution::Dgnss};
  const auto held = outage_run(g, 41, 602.0, {600.0});
  const auto free = outage_run(g, 41, 602.0, {600.0}, 0.0);
  ASSERT_EQ(held.size(), 1u);
  ASSERT_EQ(free.size(), 1u);
  std::printf("[ measured ] 600 s outage: height error %.2f m (1σ %.2f m) with the hold, %.2f m (1σ %.2f m) without; "
              "horizontal %.1f m and %.1f m\n",
              held[0].error_up_m, held[0].sigma_up_m, free[0].error_up_m, free[0].sigma_up_m, held[0].error_en_m.norm(),
              free[0].error_en_m.norm());
  EXPECT_LT(held[0].sigma_up_m, 10.0);
  EXPECT_LT(std::abs(held[0].error_up_m), 3.0 * held[0].sigma_up_m);
  EXPECT_GT(free[0].sigma_up_m, 30.0);
  EXPECT_LT(std::abs(free[0].error_up_m), 3.0 * free[0].sigma_up_m);
}

// 600 s and 3600 s (§7.2.8's later hold points), tactical grade, in optimised
// builds (an hour of 200 Hz navigation per seed). Over these times the Schuler
// loop bounds the tilt, the residual gyro biases grow the error about linearly,
// and the filter's random-walk model of the bias instability (gnss_ins_noise_from)
// makes its 1σ an upper bound rather than a fit: the drift must grow, and stay
// within the 99.9 % chi-square bound of the 1σ. The height hold keeps the
// vertical within metres, so the 3-D δ_p of §7.2.8 is the horizontal drift.
TEST(OutageDriftLong, SixHundredAndThreeThousandSixHundredSecondsStayWithinTheFilterCovariance) {
#if !defined(__OPTIMIZE__)
  GTEST_SKIP() << "an hour of navigation per seed: optimised builds only";
#else
  constexpr int kSeeds = 6;
  const ImuGrade g{"tactical_dgnss", 0.1, 0.5, 0.8, 0.05, core::NavSolution::Dgnss};
  const std::vector<double> at{60.0, 600.0, 3600.0};
  std::vector<std::vector<DriftSample>> by_time(at.size());
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto r = outage_run(g, static_cast<std::uint64_t>(100 + seed), 3602.0, at);
    ASSERT_EQ(r.size(), at.size());
    for (std::size_t i = 0; i < at.size(); ++i) by_time[i].push_back(r[i]);
  }
  double last_rms = 0.0;
  for (std::size_t i = 0; i < at.size(); ++i) {
    const DriftSummary s = summarise(by_time[i]);
    std::printf("[ measured ] tactical, %.0f s after the cut over %d seeds: horizontal drift RMS %.1f m (filter 1σ %.1f m); "
                "vertical RMS %.1f m (filter %.1f m)\n",
                at[i], kSeeds, s.rms_horizontal_m, s.predicted_horizontal_m, s.rms_up_m, s.predicted_up_m);
    EXPECT_GT(s.rms_horizontal_m, last_rms) << at[i] << " s";
    EXPECT_LE(s.ratio * s.dof, chi2_quantile(s.dof, kZ999)) << at[i] << " s: drift " << s.rms_horizontal_m << " m, 1σ "
                                                            << s.predicted_horizontal_m << " m";
    EXPECT_GE(s.min_sigma_axis_m, arw_floor_m(g.arw_dpsh, std::min(at[i], 60.0)));
    last_rms = s.rms_horizontal_m;
  }
#endif
}

// $GPFPD, then (switched over the SDK) #INSPVAXA: every sentence parses back
// with the existing parsers to the filter's state at its epoch, at the
// configured rate on whole multiples of the period, with the right status; the
// switch is clean (no sentence of the old format after the first of the new).
TEST(VirtualTerminalNav, GpfpdAndInspvaxaParseBackToTheFilterState) {
  VirtualTerminal vt(nav_config(TerminalOutputFormat::Gpfpd, 20.0));
  std::map<core::GpsTimeNs, TerminalNavOutput> outs;
  vt.set_nav_output_observer([&](const TerminalNavOutput& o) { outs[o.epoch.t] = o; });
  vt.start();
  LineClient stream(vt.port()), control(vt.sdk_port());
  ASSERT_TRUE(stream.ok());
  ASSERT_TRUE(control.ok());
  const auto feed = vt.feed();

  const core::Scenario s = scenario({hold(2), accel(8, 10), hold(10), turn(10, 45), hold(32)});
  std::vector<std::pair<core::TruthEpoch, core::ImuIncrement>> steps;
  core::synthesize_imu(s, 200.0, tactical_truth_imu(), 8, [&](const core::TruthEpoch& e, const core::ImuIncrement* inc) {
    if (inc) steps.emplace_back(e, *inc);
  });
  FixMaker fixes;
  std::size_t k = 0;
  const auto run_until = [&](double t_s) {
    for (; k < steps.size() && static_cast<double>(steps[k].first.t - kStart) * 1e-9 <= t_s + 1e-9; ++k) {
      const auto& [e, inc] = steps[k];
      feed.imu(inc);
      if (is_multiple(e.t, 100'000'000)) {
        // RTK-grade fixes in the last part.
        if (static_cast<double>(e.t - kStart) * 1e-9 >= 40.0) {
          fixes.solution = core::NavSolution::RtkFixed;
          fixes.sigma_h = 0.02;
          fixes.sigma_v = 0.04;
        }
        feed.gnss(fixes.make(e));
      }
    }
  };
  // The stream client is accepted asynchronously: feed until its first line arrives.
  std::optional<std::string> first;
  for (double t = 0.2; !first && t < 5.0; t += 0.2) {
    run_until(t);
    first = stream.line(300ms);
  }
  ASSERT_TRUE(first.has_value()) << "no output";
  run_until(25.0);
  // OUTPUT applies at the next output epoch: from then on, INSPVAXA at 50 Hz.
  EXPECT_EQ(body_of(sdk(control, "NCSDK,OUTPUT,INSPVAXA,50")), "NCSDK,OK,OUTPUT,INSPVAXA,50");
  run_until(60.0);
  const core::GpsTimeNs last_epoch = outs.rbegin()->first;

  std::vector<std::string> lines{*first};
  while (true) {
    auto l = stream.line(5s);
    if (!l) break;
    lines.push_back(*l);
    const auto* tail = lines.back().c_str();
    if (lines.back().rfind("#INSPVAXA", 0) == 0) {
      const auto log = fmts::check_novatel(tail);
      if (log.value && *fmts::gps_time_from_week_tow_ns(log.value->week, log.value->tow_ns) == last_epoch) break;
    }
  }

  int gpfpd = 0, inspvax = 0, aligning = 0, gnss = 0, rtk = 0;
  std::optional<core::GpsTimeNs> prev;
  std::int64_t period = 50'000'000;
  for (const auto& l : lines) {
    core::NavEpoch got;
    std::optional<std::uint8_t> status;
    if (l.rfind("$GPFPD", 0) == 0) {
      ASSERT_EQ(inspvax, 0) << "a $GPFPD after the switch to #INSPVAXA: " << l;
      const auto p = fmts::parse_gpfpd(l);
      ASSERT_TRUE(p.value) << l;
      got = p.value->epoch;
      status = p.value->status;
      ++gpfpd;
    } else {
      ASSERT_EQ(l.rfind("#INSPVAXA", 0), 0u) << l;
      const auto log = fmts::check_novatel(l);
      ASSERT_TRUE(log.value) << l;
      const auto p = fmts::parse_inspvax(*log.value);
      ASSERT_TRUE(p.value) << l;
      got = *p.value;
      if (inspvax == 0) {
        // The change applies at the next GPFPD epoch; INSPVAXA starts at the first 50 Hz epoch from there.
        EXPECT_GE(got.t - *prev, 50'000'000) << l;
        EXPECT_LT(got.t - *prev, 70'000'000) << l;
        period = 20'000'000;
      }
      ++inspvax;
    }
    ASSERT_TRUE(is_multiple(got.t, period)) << l;
    if (prev && inspvax != 1) {
      EXPECT_EQ(got.t - *prev, period) << l;
    }
    prev = got.t;
    const auto it = outs.find(got.t);
    ASSERT_NE(it, outs.end()) << "no filter output at the epoch of " << l;
    const TerminalNavOutput& o = it->second;
    const bool gp = status.has_value();
    switch (o.mode) {
      case TerminalNavMode::Aligning:
        ++aligning;
        if (gp) {
          EXPECT_EQ(*status, 0x01);
        }
        EXPECT_EQ(got.solution, core::NavSolution::None) << l;
        continue;  // no navigation fields yet
      case TerminalNavMode::Gnss:
        ++gnss;
        if (gp) {
          EXPECT_EQ(*status, 0x03);
        }
        EXPECT_EQ(got.solution, gp ? core::NavSolution::Single : core::NavSolution::Dgnss) << l;
        break;
      case TerminalNavMode::Rtk:
        ++rtk;
        if (gp) {
          EXPECT_EQ(*status, 0x05);
        }
        EXPECT_EQ(got.solution, core::NavSolution::RtkFixed) << l;
        break;
      case TerminalNavMode::Inertial: ADD_FAILURE() << "inertial with fixes at 10 Hz: " << l; break;
    }
    const core::NavEpoch& e = o.epoch;
    // Tolerances: half a unit of the last written digit (GPFPD 3/8/2/3 decimals, INSPVAX 9/11/4/4).
    const double ang = gp ? 0.0006 : 1e-8, ll = gp ? 6e-9 : 6e-11, h = gp ? 0.006 : 6e-5, v = gp ? 6e-4 : 6e-5;
    EXPECT_NEAR(core::rad_to_deg(core::wrap_pi(got.heading_rad - e.heading_rad)), 0.0, ang) << l;
    EXPECT_NEAR(core::rad_to_deg(got.pitch_rad), core::rad_to_deg(e.pitch_rad), ang) << l;
    EXPECT_NEAR(core::rad_to_deg(got.roll_rad), core::rad_to_deg(e.roll_rad), ang) << l;
    EXPECT_NEAR(core::rad_to_deg(got.lat_rad), core::rad_to_deg(e.lat_rad), ll) << l;
    EXPECT_NEAR(core::rad_to_deg(got.lon_rad), core::rad_to_deg(e.lon_rad), ll) << l;
    EXPECT_NEAR(got.height_m, e.height_m, h) << l;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(got.v_enu_mps[i], e.v_enu_mps[i], v) << l;
  }
  EXPECT_GT(aligning, 0);
  EXPECT_GT(gnss, 200);
  EXPECT_GT(rtk, 500);
  EXPECT_GT(gpfpd, 400);
  EXPECT_GT(inspvax, 1500);
  EXPECT_EQ(prev, last_epoch);
  EXPECT_EQ(vt.output_format(), TerminalOutputFormat::Inspvaxa);
  EXPECT_DOUBLE_EQ(vt.output_rate_hz(), 50.0);
}

// Every SDK command and every kind of error; the connection stays open.
TEST(VirtualTerminalSdk, CommandsRepliesAndErrors) {
  VirtualTerminalConfig cfg;
  cfg.serial_number = "VT-42";
  VirtualTerminal vt(cfg);
  vt.start();
  EXPECT_EQ(vt.sdk_endpoint(), "127.0.0.1:" + std::to_string(vt.sdk_port()));
  EXPECT_NE(vt.sdk_port(), vt.port());
  LineClient c(vt.sdk_port());
  ASSERT_TRUE(c.ok());
  const auto ask = [&](const std::string& body) { return body_of(sdk(c, body)); };
  const auto expect_err = [&](const std::string& reply, const std::string& cmd, const std::string& words) {
    const std::string b = body_of(reply);
    EXPECT_EQ(b.rfind("NCSDK,ERR," + cmd + ",", 0), 0u) << b;
    EXPECT_NE(b.find(words), std::string::npos) << b << " does not say " << words;
    EXPECT_EQ(std::count(b.begin(), b.end(), ','), 3) << "the message holds no comma: " << b;
  };

  EXPECT_EQ(ask("NCSDK,IDN"), "NCSDK,OK,IDN,navcal,VT-1,VT-42,2.0.0");
  EXPECT_EQ(ask("NCSDK,STATUS"), "NCSDK,OK,STATUS,INTERNAL,GTIMU,100,ALIGNING,0");
  EXPECT_EQ(ask("NCSDK,IMU,EXTERNAL"), "NCSDK,OK,IMU,EXTERNAL");
  EXPECT_EQ(ask("NCSDK,OUTPUT,GPFPD,50"), "NCSDK,OK,OUTPUT,GPFPD,50");
  // Pending until the next output epoch: nothing has run yet.
  EXPECT_EQ(ask("NCSDK,STATUS"), "NCSDK,OK,STATUS,INTERNAL,GTIMU,100,ALIGNING,0");
  EXPECT_EQ(ask("NCSDK,OUTPUT,GTIMU,2000"), "NCSDK,OK,OUTPUT,GTIMU,2000");
  EXPECT_EQ(ask("NCSDK,OUTPUT,INSPVAXA,12.5"), "NCSDK,OK,OUTPUT,INSPVAXA,12.5");
  EXPECT_EQ(ask("NCSDK,RESET"), "NCSDK,OK,RESET");

  expect_err(sdk(c, "NCSDK,OUTPUT,GPFPD,500"), "OUTPUT", "200 Hz");
  expect_err(sdk(c, "NCSDK,OUTPUT,INSPVAXA,201"), "OUTPUT", "200 Hz");
  expect_err(sdk(c, "NCSDK,OUTPUT,GTIMU,2001"), "OUTPUT", "2000 Hz");
  expect_err(sdk(c, "NCSDK,OUTPUT,GTIMU,0.5"), "OUTPUT", "limits 1 to 2000");
  expect_err(sdk(c, "NCSDK,OUTPUT,GTIMU,fast"), "OUTPUT", "must be a number");
  expect_err(sdk(c, "NCSDK,OUTPUT,NMEA,10"), "OUTPUT", "GTIMU or GPFPD or INSPVAXA");
  expect_err(sdk(c, "NCSDK,OUTPUT,GPFPD"), "OUTPUT", "takes 2 arguments; got 1");
  expect_err(sdk(c, "NCSDK,IMU"), "IMU", "takes 1 argument; got 0");
  expect_err(sdk(c, "NCSDK,IMU,INTERNAL,EXTERNAL"), "IMU", "takes 1 argument; got 2");
  expect_err(sdk(c, "NCSDK,IMU,BOTH"), "IMU", "INTERNAL or EXTERNAL");
  expect_err(sdk(c, "NCSDK,IDN,1"), "IDN", "takes 0 arguments; got 1");
  expect_err(sdk(c, "NCSDK,STATUS,now"), "STATUS", "takes 0 arguments");
  expect_err(sdk(c, "NCSDK,FLY"), "FLY", "unknown command");
  expect_err(sdk(c, "XXSDK,IDN"), "IDN", "$NCSDK");
  // Bad and missing checksums.
  std::string bad = fmts::nmea_frame("NCSDK,IDN");
  bad[bad.size() - 3] = bad[bad.size() - 3] == '0' ? '1' : '0';
  c.send(bad);
  expect_err(c.line().value_or(""), "IDN", "bad checksum");
  c.send("$NCSDK,IDN\r\n");
  expect_err(c.line().value_or(""), "IDN", "no checksum");
  // An overlong line is refused and skipped; the next request is answered.
  c.send("$NCSDK,IDN," + std::string(300, 'A') + "*00\r\n");
  expect_err(c.line().value_or(""), "UNKNOWN", "longer than 256 bytes");
  // Two requests in one write: two replies, in order.
  c.send(fmts::nmea_frame("NCSDK,IMU,INTERNAL") + fmts::nmea_frame("NCSDK,IDN"));
  EXPECT_EQ(body_of(c.line().value_or("")), "NCSDK,OK,IMU,INTERNAL");
  EXPECT_EQ(body_of(c.line().value_or("")), "NCSDK,OK,IDN,navcal,VT-1,VT-42,2.0.0");
  // The last pending change (GTIMU settings kept: INSPVAXA 12.5 Hz, INTERNAL) applies
  // at the next output epoch of the current GTIMU 100 Hz stream.
  PlateMotion m;
  m.C_plate_n.setIdentity();
  m.omega_np_p_radps.setZero();
  m.dt_s = 0.005;
  for (int i = 1; i <= 4; ++i) {
    m.t = kStart + i * 5'000'000;
    vt.on_plate_motion(m);
  }
  EXPECT_EQ(ask("NCSDK,STATUS"), "NCSDK,OK,STATUS,INTERNAL,INSPVAXA,12.5,ALIGNING,0");
  EXPECT_EQ(vt.output_format(), TerminalOutputFormat::Inspvaxa);
}

// IMU,EXTERNAL / IMU,INTERNAL really switch the increments the filter uses:
// the own IMU rests on a level plate, the external one accelerates at 1 m/s².
TEST(VirtualTerminalSdk, ImuSourceSwitchChangesWhatTheFilterUses) {
  VirtualTerminalConfig cfg = nav_config(TerminalOutputFormat::Gpfpd, 10.0);
  cfg.imu_source = TerminalImuSource::Internal;
  cfg.nav.gyrocompass_s = 3.0;  // a perfect own IMU: a short gyrocompass is exact
  VirtualTerminal vt(cfg);
  vt.start();
  LineClient c(vt.sdk_port());
  ASSERT_TRUE(c.ok());
  // Plate level at azimuth 0, mounted +z: body x east (heading 90°), as the external vehicle.
  const core::Scenario s = scenario({hold(2), accel(40, 40)}, 90.0);
  std::vector<core::ImuIncrement> ext = core::synthesize_imu(s, 200.0, core::ImuErrorModel{}, 1);
  std::size_t k = 0;
  const auto run_until = [&](double t_s) {
    for (; k < ext.size() && static_cast<double>(ext[k].t - kStart) * 1e-9 <= t_s + 1e-9; ++k) {
      PlateMotion m;
      m.t = ext[k].t;
      m.dt_s = ext[k].dt_s;
      m.C_plate_n.setIdentity();
      m.omega_np_p_radps.setZero();
      vt.on_plate_motion(m);
      vt.on_external_imu(ext[k]);
    }
  };
  const auto speed = [&] { return vt.nav_output().epoch.v_enu_mps.head<2>().norm(); };

  run_until(5.0);
  ASSERT_EQ(vt.nav_mode(), TerminalNavMode::Inertial) << "gyrocompassed on the plate";
  EXPECT_LT(speed(), 0.01) << "the external IMU (at 3 m/s now) is ignored while INTERNAL";
  EXPECT_NEAR(core::rad_to_deg(vt.nav_output().epoch.heading_rad), 90.0, 0.5);
  EXPECT_EQ(body_of(sdk(c, "NCSDK,IMU,EXTERNAL")), "NCSDK,OK,IMU,EXTERNAL");
  run_until(15.0);
  EXPECT_EQ(vt.imu_source(), TerminalImuSource::External);
  EXPECT_NEAR(speed(), 10.0, 0.2) << "10 s of the external 1 m/s²";
  EXPECT_EQ(body_of(sdk(c, "NCSDK,STATUS")).rfind("NCSDK,OK,STATUS,EXTERNAL,GPFPD,10,INERTIAL,", 0), 0u);
  EXPECT_EQ(body_of(sdk(c, "NCSDK,IMU,INTERNAL")), "NCSDK,OK,IMU,INTERNAL");
  run_until(25.0);
  EXPECT_EQ(vt.imu_source(), TerminalImuSource::Internal);
  EXPECT_NEAR(speed(), 10.0, 0.2) << "the resting own IMU: no more acceleration";
  // RESET: a new alignment.
  EXPECT_EQ(body_of(sdk(c, "NCSDK,RESET")), "NCSDK,OK,RESET");
  EXPECT_EQ(vt.nav_mode(), TerminalNavMode::Aligning);
  EXPECT_EQ(body_of(sdk(c, "NCSDK,STATUS")).rfind("NCSDK,OK,STATUS,INTERNAL,GPFPD,10,ALIGNING,", 0), 0u);
  run_until(30.0);
  EXPECT_EQ(vt.nav_mode(), TerminalNavMode::Inertial);
  EXPECT_LT(speed(), 0.01);
}

// OUTPUT over the SDK changes the stream: GTIMU lines, then GPFPD lines from an
// output epoch on, at the new rate.
TEST(VirtualTerminalSdk, OutputSwitchChangesTheStream) {
  VirtualTerminalConfig cfg = nav_config(TerminalOutputFormat::Gtimu, 100.0);
  cfg.imu_source = TerminalImuSource::Internal;
  VirtualTerminal vt(cfg);
  vt.start();
  LineClient stream(vt.port()), c(vt.sdk_port());
  ASSERT_TRUE(stream.ok());
  ASSERT_TRUE(c.ok());
  core::GpsTimeNs t = kStart;
  const auto run = [&](double seconds) {
    for (int i = 0; i < static_cast<int>(std::lround(seconds * 1000)); ++i) {
      PlateMotion m;
      t += 1'000'000;
      m.t = t;
      m.dt_s = 0.001;
      m.C_plate_n.setIdentity();
      m.omega_np_p_radps.setZero();
      vt.on_plate_motion(m);
    }
  };
  std::optional<std::string> first;
  for (int i = 0; i < 50 && !first; ++i) {
    run(0.1);
    first = stream.line(200ms);
  }
  ASSERT_TRUE(first && first->rfind("$GTIMU", 0) == 0) << first.value_or("(none)");
  run(1.0);
  EXPECT_EQ(body_of(sdk(c, "NCSDK,OUTPUT,GPFPD,5")), "NCSDK,OK,OUTPUT,GPFPD,5");
  run(3.0);
  // Read up to the last GPFPD epoch fed (a whole multiple of 200 ms).
  const core::GpsTimeNs last_fpd = t / 200'000'000 * 200'000'000;
  std::vector<std::string> lines{*first};
  while (auto l = stream.line(10s)) {
    lines.push_back(*l);
    const auto p = fmts::parse_gpfpd(*l);
    if (p.value && p.value->epoch.t == last_fpd) break;
  }
  std::size_t gtimu = 0, gpfpd = 0;
  core::GpsTimeNs last_gtimu = 0;
  std::optional<core::GpsTimeNs> prev_fpd;
  for (const auto& l : lines) {
    if (l.rfind("$GTIMU", 0) == 0) {
      ASSERT_EQ(gpfpd, 0u) << "GTIMU after the switch";
      const auto p = fmts::parse_gtimu(l);
      ASSERT_TRUE(p.sample) << l;
      last_gtimu = p.sample->device_time_ns;
      ++gtimu;
    } else {
      const auto p = fmts::parse_gpfpd(l);
      ASSERT_TRUE(p.value) << l;
      const core::GpsTimeNs te = p.value->epoch.t;
      EXPECT_TRUE(is_multiple(te, 200'000'000)) << l;
      if (!prev_fpd) {
        EXPECT_GT(te, last_gtimu);
      } else {
        EXPECT_EQ(te - *prev_fpd, 200'000'000);
      }
      prev_fpd = te;
      EXPECT_EQ(p.value->status, 0x01) << "aligning (the 60 s gyrocompass is not over): " << l;
      ++gpfpd;
    }
  }
  EXPECT_GT(gtimu, 100u);
  EXPECT_GE(gpfpd, 13u);  // ≈ 3 s at 5 Hz
  EXPECT_EQ(prev_fpd, last_fpd) << "every GPFPD epoch up to the last one fed";
}

// The own IMU's full model shows in $GTIMU: accelerometer scale factor, bias and
// misalignment in the mean over a tilted plate; seeded noise is reproducible.
TEST(VirtualTerminalOwnImu, AccelerometerModelShowsInGtimuOnATiltedPlate) {
  const auto run = [](std::uint64_t seed, VirtualTerminalConfig* used) {
    VirtualTerminalConfig cfg;
    cfg.latitude_rad = core::deg_to_rad(kLatDeg);
    cfg.height_m = kHeight;
    cfg.seed = seed;
    cfg.output_rate_hz = 100.0;
    constexpr double mg = 1e-3 * core::kStandardGravity_mps2;
    cfg.imu.accel.scale_factor_error = {5000e-6, -3000e-6, 2000e-6};
    cfg.imu.accel.bias_mps2 = {2.0 * mg, -1.5 * mg, 1.0 * mg};
    cfg.imu.accel.misalignment_rad(0, 1) = core::arcsec_to_rad(1000.0);  // M_xy: f_y seen by accel x
    cfg.imu.accel.misalignment_rad(2, 1) = core::arcsec_to_rad(800.0);   // M_zy
    cfg.imu.accel.vrw_mpspsqrts = 0.05 / 60.0;
    cfg.imu.accel_noise.bias_white_sigma = 0.5 * mg;
    cfg.imu.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(0.2);
    if (used) *used = cfg;
    VirtualTerminal vt(cfg);
    vt.start();
    LineClient stream(vt.port());
    // Plate tilted 30° about its x (east) axis.
    const double a = core::deg_to_rad(30.0);
    Eigen::Matrix3d C;
    C << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
    core::GpsTimeNs t = kStart;
    const auto step = [&] {
      PlateMotion m;
      t += 2'000'000;
      m.t = t;
      m.dt_s = 0.002;
      m.C_plate_n = C;
      m.omega_np_p_radps.setZero();
      vt.on_plate_motion(m);
    };
    std::map<core::GpsTimeNs, core::ImuSample> got;
    for (int i = 0; i < 200 && got.empty(); ++i) {
      for (int j = 0; j < 50; ++j) step();
      if (auto l = stream.line(100ms)) got[fmts::parse_gtimu(*l).sample->device_time_ns] = *fmts::parse_gtimu(*l).sample;
    }
    for (int j = 0; j < 5000; ++j) step();  // 10 s
    // Read up to the last sample fed (t is a whole multiple of the 10 ms period).
    while (auto l = stream.line(10s)) {
      const auto p = fmts::parse_gtimu(*l);
      EXPECT_TRUE(p.sample) << *l;
      if (!p.sample) break;
      got[p.sample->device_time_ns] = *p.sample;
      if (p.sample->device_time_ns == t) break;
    }
    return std::make_pair(got, C);
  };
  VirtualTerminalConfig cfg;
  const auto [a, C] = run(21, &cfg);
  ASSERT_GT(a.size(), 900u);
  const double g = core::normal_gravity_mps2(cfg.latitude_rad, cfg.height_m);
  const Eigen::Vector3d f_true = C.transpose() * Eigen::Vector3d(0, 0, g);  // mounted +z: body = plate
  const Eigen::Vector3d expected = cfg.imu.accel.transfer_matrix() * f_true +
                                   (Eigen::Vector3d::Ones() + cfg.imu.accel.scale_factor_error).cwiseProduct(cfg.imu.accel.bias_mps2);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& [t, s] : a) mean += s.accel_mps2;
  mean /= static_cast<double>(a.size());
  // Without the error model the mean would be f_true; the terms are several mg each.
  const double tol = 0.2e-3 * core::kStandardGravity_mps2;  // 0.2 mg: noise of the mean and 1e-4 g rounding
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(mean[i], expected[i], tol) << "axis " << i;
    EXPECT_GT(std::abs(expected[i] - f_true[i]), 10 * tol) << "axis " << i << ": the error terms are visible";
  }
  // Seeded: the same seed gives the same samples at the same epochs, another seed does not.
  const auto b = run(21, nullptr).first;
  const auto d = run(22, nullptr).first;
  std::size_t same = 0, common = 0, differ = 0;
  for (const auto& [t, s] : a) {
    if (auto it = b.find(t); it != b.end()) {
      ++common;
      same += s.accel_mps2 == it->second.accel_mps2 && s.gyro_radps == it->second.gyro_radps;
    }
    if (auto it = d.find(t); it != d.end()) differ += s.accel_mps2 != it->second.accel_mps2;
  }
  EXPECT_GT(common, 800u);
  EXPECT_EQ(same, common);
  EXPECT_GT(differ, 500u);
}

// The lever arm: RTK fixes of an antenna 1.8 m from the IMU; the output is the
// IMU's position (a filter without the lever arm would be off by it).
TEST(VirtualTerminalNav, OutputIsTheImuPositionWithALeverArm) {
  VirtualTerminalConfig cfg = nav_config(TerminalOutputFormat::Gpfpd, 10.0);
  cfg.nav.lever_arm_b_m = {1.0, 0.5, 1.4};
  VirtualTerminal vt(cfg);
  std::vector<TerminalNavOutput> outs;
  vt.set_nav_output_observer([&](const TerminalNavOutput& o) { outs.push_back(o); });
  const auto feed = vt.feed();
  FixMaker fixes;
  fixes.lever_arm_b_m = cfg.nav.lever_arm_b_m;
  fixes.solution = core::NavSolution::RtkFixed;
  fixes.sigma_h = 0.02;
  fixes.sigma_v = 0.04;
  fixes.sigma_vel = 0.02;
  std::map<core::GpsTimeNs, core::TruthEpoch> truth;
  core::synthesize_imu(scenario({hold(2), accel(8, 10), turn(10, 90), hold(5), turn(10, -60), hold(10)}), 200.0,
                       tactical_truth_imu(), 3, [&](const core::TruthEpoch& e, const core::ImuIncrement* inc) {
                         if (!inc) return;
                         feed.imu(*inc);
                         if (!is_multiple(e.t, 100'000'000)) return;
                         truth[e.t] = e;
                         feed.gnss(fixes.make(e));
                       });
  int n = 0;
  double worst_h = 0.0, worst_v = 0.0;
  for (const auto& o : outs) {
    if (static_cast<double>(o.epoch.t - kStart) * 1e-9 < 20.0) continue;
    ASSERT_EQ(o.mode, TerminalNavMode::Rtk);
    const auto& tr = truth.at(o.epoch.t);
    worst_h = std::max(worst_h, horizontal_error_m(o.epoch.lat_rad, o.epoch.lon_rad, tr.lat_rad, tr.lon_rad));
    worst_v = std::max(worst_v, std::abs(o.epoch.height_m - tr.height_m));
    ++n;
  }
  EXPECT_GT(n, 200);
  std::printf("[ measured ] with a 1.8 m lever arm and RTK fixes: worst horizontal error %.3f m, vertical %.3f m\n", worst_h, worst_v);
  EXPECT_LT(worst_h, 0.15);
  EXPECT_LT(worst_v, 0.15);
}

// Bad configs are refused naming the problem.
TEST(VirtualTerminalNav, RejectsNavigationRatesAboveTheFormatLimit) {
  VirtualTerminalConfig c = nav_config(TerminalOutputFormat::Gpfpd, 500.0);
  try {
    VirtualTerminal vt(c);
    FAIL() << "accepted GPFPD at 500 Hz";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("1…200 Hz for GPFPD"), std::string::npos) << e.what();
  }
  c.output_rate_hz = 100.0;
  c.nav.gyrocompass_s = 0.5;
  EXPECT_THROW(VirtualTerminal{c}, std::invalid_argument);
}

// INSPVAXA formatting on its own: round trip through check_novatel/parse_inspvax.
TEST(FormatInspvaxa, RoundTripsThroughTheParserAndCrc) {
  core::NavEpoch e;
  e.t = core::gps_time_from_week_tow(2301, 345678.125);
  e.lat_rad = core::deg_to_rad(-33.123456789012);
  e.lon_rad = core::deg_to_rad(151.98765432101);
  e.height_m = 123.4567;
  e.v_enu_mps = {1.2345, -6.789, 0.0123};
  e.roll_rad = core::deg_to_rad(-2.5);
  e.pitch_rad = core::deg_to_rad(1.25);
  e.heading_rad = core::deg_to_rad(359.9999);
  for (const auto sol : {core::NavSolution::None, core::NavSolution::InertialOnly, core::NavSolution::Single,
                         core::NavSolution::Dgnss, core::NavSolution::RtkFloat, core::NavSolution::RtkFixed}) {
    fmts::InspvaxExtra x;
    x.ins_status = fmts::ins_status_for(sol);
    x.pos_type = fmts::position_type_for(sol);
    x.undulation_m = -20.5;
    const std::string line = fmts::format_inspvaxa(e, x);
    ASSERT_EQ(line.substr(line.size() - 2), "\r\n");
    const auto log = fmts::check_novatel(line);
    ASSERT_TRUE(log.value) << line;
    EXPECT_EQ(log.value->time_status, "FINESTEERING");
    const auto p = fmts::parse_inspvax(*log.value);
    ASSERT_TRUE(p.value) << line;
    EXPECT_EQ(p.value->t, e.t);
    EXPECT_EQ(p.value->solution, sol) << line;
    EXPECT_NEAR(p.value->lat_rad, e.lat_rad, 1e-12);
    EXPECT_NEAR(p.value->lon_rad, e.lon_rad, 1e-12);
    EXPECT_NEAR(p.value->height_m, e.height_m, 1e-4);
    EXPECT_TRUE(p.value->v_enu_mps.isApprox(e.v_enu_mps, 1e-4));
    EXPECT_NEAR(p.value->roll_rad, e.roll_rad, 1e-10);
    EXPECT_NEAR(p.value->pitch_rad, e.pitch_rad, 1e-10);
    EXPECT_NEAR(p.value->heading_rad, e.heading_rad, 1e-10);
    // One changed byte: the CRC catches it.
    std::string bad = line;
    bad[20] = bad[20] == '1' ? '2' : '1';
    EXPECT_FALSE(fmts::check_novatel(bad).value);
  }
}
