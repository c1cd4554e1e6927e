#pragma once
// The GNSS/INS joint simulator (SPEC §6.3.2, §7.2.5.1), as procedures see it.
// SI units and radians; time tags int64 ns since the GPS epoch (GPST).
// Implementations: GsimSimulator (GSIM/1 over TCP, gsim_simulator.hpp); adapters
// for real simulators (SimREMOTE, Skydel, SCPI) are thin translators behind this
// interface.
//
// A run: connect(); load(scenario); configure_imu(); configure_gnss(); arm();
// run(); read next_truth() (the 200 Hz truth record) and next_event() until the
// Ended state event; stop(). Keep a SimulatorSafeGuard in scope from load() on so
// that every exit path leaves the RF off and the scenario stopped.
#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/core/time.hpp"

namespace navcal::drivers {

/// Simulator state, numbered as Spirent SimREMOTE (and GSIM/1's "code").
enum class SimState : std::uint8_t { None = 0, Loading = 1, Ready = 2, Arming = 3, Armed = 4, Running = 5, Paused = 6, Ended = 7 };
/// "none", "loading", "ready", "arming", "armed", "running", "paused", "ended".
std::string_view to_string(SimState s);
/// Inverse of to_string; nullopt for anything else.
std::optional<SimState> parse_sim_state(std::string_view s);

/// The simulated IMU's output format on its serial line: NMEA $GTIMU text
/// (formats::format_gtimu, 4 decimals) or the binary frame of gsim_imu_frame.hpp.
enum class SimImuFormat : std::uint8_t { Gtimu, Binary };
/// "gtimu", "binary".
std::string_view to_string(SimImuFormat f);
std::optional<SimImuFormat> parse_sim_imu_format(std::string_view s);

/// The simulated IMU (§6.3.2 Table 1, §7.2.5.1 a, d).
struct SimImuConfig {
  double rate_hz = 200.0;                  ///< output rate, 1…2000 Hz
  SimImuFormat format = SimImuFormat::Gtimu;
  int baud = 460800;                       ///< serial line, 9600…921600; must carry rate × frame size × 10 bits
  core::ImuErrorModel model;               ///< Table 1 error model (the turntable results)
  std::uint64_t seed = 1;                  ///< noise stream seed
  /// Mounting: rotation from the vehicle body frame to the sensor axes,
  /// x_sensor = C_b_s·x_body (orthonormal, det +1).
  Eigen::Matrix3d C_b_s = Eigen::Matrix3d::Identity();
  /// Sensor sync delay [s], −1 ms…+1 ms (Table 2): the IMU's time tags and its
  /// output are shifted by this much against the RF (truth) time.
  double sync_delay_s = 0.0;
};

/// Grade of the GNSS solution the simulated signal supports (§5.6).
enum class SimGnssGrade : std::uint8_t { Dgnss, Rtk };
/// "dgnss", "rtk".
std::string_view to_string(SimGnssGrade g);
std::optional<SimGnssGrade> parse_sim_gnss_grade(std::string_view s);

/// The GNSS fixes the terminal's receiver makes from the simulated RF.
struct SimGnssConfig {
  /// Fix rate, 1…20 Hz, a whole divisor of the 200 Hz truth rate (1, 2, 4, 5, 8, 10, 20).
  double rate_hz = 10.0;
  SimGnssGrade grade = SimGnssGrade::Dgnss;
  /// 1σ overrides; NaN = the grade's default (sigma_defaults()). Horizontal σ is
  /// per horizontal axis (east and north each), vertical σ is up.
  double sigma_h_m = core::NavEpoch::kNaN;
  double sigma_v_m = core::NavEpoch::kNaN;
  double sigma_vel_mps = core::NavEpoch::kNaN;  ///< per ENU axis
  /// Correlation time of the position errors [s] (first-order Gauss–Markov);
  /// 0 = white. Velocity errors are white.
  double correlation_time_s = 0.0;
  /// Antenna phase centre relative to the IMU, body frame (x forward, y left, z up) [m].
  Eigen::Vector3d lever_arm_b_m = Eigen::Vector3d::Zero();
  std::uint64_t seed = 2;

  struct Sigmas { double h_m, v_m, vel_mps; };
  /// §5.6 classes: DGNSS H 0.5 m, V 0.8 m, velocity 0.05 m/s; RTK H 0.03 m,
  /// V 0.05 m, velocity 0.02 m/s (1σ).
  static Sigmas sigma_defaults(SimGnssGrade g) {
    return g == SimGnssGrade::Rtk ? Sigmas{0.03, 0.05, 0.02} : Sigmas{0.5, 0.8, 0.05};
  }
  /// The σ in effect: overrides where given, the grade's defaults elsewhere.
  Sigmas sigmas() const {
    Sigmas s = sigma_defaults(grade);
    if (sigma_h_m == sigma_h_m) s.h_m = sigma_h_m;
    if (sigma_v_m == sigma_v_m) s.v_m = sigma_v_m;
    if (sigma_vel_mps == sigma_vel_mps) s.vel_mps = sigma_vel_mps;
    return s;
  }
};

struct SimStatus {
  SimState state = SimState::None;
  core::GpsTimeNs sim_time = 0;     ///< scenario time now (start before RUN, end after it ended)
  core::GpsTimeNs scenario_start = 0;
  double scenario_duration_s = 0.0;
  bool gps_on = false, bds_on = false, glonass_on = false, galileo_on = false;
  int satellites_off = 0;           ///< single satellites switched off by SIGNAL
  double power_offset_db = 0.0;
  int satellites = 0;               ///< satellites the receiver would use now
  double pdop = core::NavEpoch::kNaN;
  bool truth_subscribed = false;
};

/// What a simulator reports on its own.
struct SimEvent {
  enum class Kind : std::uint8_t { State, Pps };
  Kind kind = Kind::State;
  SimState state = SimState::None;  ///< Kind::State: the new state
  core::GpsTimeNs t = 0;            ///< scenario time of the event (the whole second for Pps)
};

struct SimCounters {
  std::uint64_t requests = 0;
  std::uint64_t truth_received = 0;
  std::uint64_t events_received = 0;
  std::uint64_t garbage_lines = 0;    ///< lines that were neither a reply nor an event (skipped)
  std::uint64_t stray_replies = 0;    ///< replies to no pending request (late after a timeout)
  std::uint64_t truth_dropped = 0;    ///< truth epochs lost to a full queue
  std::uint64_t gnss_received = 0;    ///< receiver fixes
  std::uint64_t gnss_dropped = 0;     ///< fixes lost to a full queue
  std::uint64_t events_dropped = 0;   ///< events lost to a full queue
};

class NavSimulator {
 public:
  virtual ~NavSimulator() = default;

  /// Human-readable identity used in messages ("simulator 127.0.0.1:4711").
  virtual std::string name() const = 0;
  /// Connect and subscribe to what the driver records. Throws DeviceError.
  virtual void connect() = 0;
  virtual void close() noexcept = 0;
  /// The simulator's identification string.
  virtual std::string identify() = 0;
  virtual SimStatus status() = 0;

  /// Load a scenario (S.json text, Appendix C; scenario_json.hpp); `start`
  /// overrides the scenario's start time. Throws DeviceError naming the field
  /// the simulator refused. Resets the RF to all systems on at 0 dB.
  virtual void load(const std::string& scenario_json_text, std::optional<core::GpsTimeNs> start = std::nullopt) = 0;
  virtual void configure_imu(const SimImuConfig& c) = 0;
  virtual void configure_gnss(const SimGnssConfig& c) = 0;
  virtual void arm() = 0;
  virtual void run() = 0;
  /// Stop the scenario and switch every signal off. Never throws; safe on any path.
  virtual void stop() noexcept = 0;

  /// `target`: "ALL", a system ("GPS", "BDS", "GLONASS", "GALILEO") or a
  /// satellite ("G05", "C12", "R03", "E20"). Switching off is the outage.
  /// `at`: at that scenario time instead of now (a timed change; the scenario
  /// must be armed or running and not yet past it), exact whatever the lag
  /// between the simulator and its readers.
  virtual void set_signal(const std::string& target, bool on, std::optional<core::GpsTimeNs> at = std::nullopt) = 0;
  /// RF power offset from the nominal level [dB].
  virtual void set_power(double offset_db) = 0;
  /// Scenario time now.
  virtual core::GpsTimeNs time() = 0;

  /// Next truth epoch (200 Hz, in order); nullopt on timeout. After the link is
  /// lost, drains what arrived and then throws DeviceError.
  virtual std::optional<core::NavEpoch> next_truth(std::chrono::milliseconds timeout) = 0;
  /// Next GNSS fix the simulator handed the terminal (position, velocity,
  /// solution, satellites, PDOP; no attitude), in order; nullopt on timeout or
  /// from a simulator that does not report its fixes; throws as next_truth.
  virtual std::optional<core::NavEpoch> next_gnss(std::chrono::milliseconds timeout) = 0;
  /// Next state change or 1 PPS event; nullopt on timeout; throws as next_truth.
  virtual std::optional<SimEvent> next_event(std::chrono::milliseconds timeout) = 0;
  virtual SimCounters counters() const = 0;
};

/// Stops the simulator (scenario stopped, RF off) when it leaves scope, on every
/// exit path (exceptions included).
class SimulatorSafeGuard {
 public:
  explicit SimulatorSafeGuard(NavSimulator& s) : s_(s) {}
  ~SimulatorSafeGuard() { s_.stop(); }
  SimulatorSafeGuard(const SimulatorSafeGuard&) = delete;
  SimulatorSafeGuard& operator=(const SimulatorSafeGuard&) = delete;

 private:
  NavSimulator& s_;
};

}  // namespace navcal::drivers
