#pragma once
// Virtual GNSS/INS terminal. It senses the table plate's motion, the earth rate
// and gravity at the lab through its own full IMU error model
// (core::ImuErrorModel through core::ImuSynthesizer: gyro and accelerometer
// bias, scale factor, misalignment, random walks, bias instability, Table 1's
// white noise; seeded), runs a GNSS/INS filter (terminal_navigator.hpp: initial
// alignment, then core::GnssInsFilter) on the IMU it is told to use — its own,
// or the simulator's fed through on_external_imu (§7.2.5.1 c) — aided by the
// simulator's GNSS fixes (on_gnss), and streams one of
//   $GTIMU    its own IMU, mean rates over each output period (as the real terminal);
//   $GPFPD    the navigation solution (status byte per nmea0183.hpp: 0x01
//             aligning, 0x02 inertial only, 0x03 GNSS-aided, 0x05 RTK-aided);
//   #INSPVAXA the same as a NovAtel log (INS status / position type per
//             novatel.hpp's ins_status_for / position_type_for; height written
//             as MSL with undulation 0, i.e. the ellipsoidal height)
// to every TCP client, at the output rate on whole multiples of the period in
// GPS time. A navigation sentence carries the filter's state at the output
// epoch, time-tagged with that IMU epoch (an increment straddling an output
// epoch is split there, assuming a constant rate over it).
//
// The own IMU samples at the output rate while the output is $GTIMU and at
// internal_imu_rate_hz otherwise; the navigation runs on whichever increments
// the selected source gives (in GTIMU mode with the own IMU: the GTIMU samples).
//
// Control: the SDK server on its own port (terminal_sdk.hpp for the protocol).
// A change of IMU source or output format/rate is applied, all of it at once, at
// the next output epoch (a whole multiple of the current output period reached
// by the own IMU's or the navigation's time line); RESET restarts the navigation
// (a new alignment) at once.
//
// Threads: on_plate_motion (the table's physics thread), the feed() handlers
// (the simulator's thread) and the SDK (the io thread) may run concurrently;
// they share one lock. Output is handed to the io thread and never blocks them.
#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/orientation.hpp"
#include "navcal/drivers/emulators/plate_motion.hpp"
#include "navcal/drivers/emulators/simulator_feed.hpp"
#include "navcal/drivers/emulators/terminal_navigator.hpp"
#include "navcal/drivers/emulators/terminal_sdk.hpp"

namespace navcal::drivers::emulators {

struct VirtualTerminalConfig {
  std::string host = "127.0.0.1";
  int port = 0;                       ///< output stream; 0 = pick a free port
  int sdk_port = 0;                   ///< SDK control server; 0 = pick a free port
  TerminalOutputFormat output_format = TerminalOutputFormat::Gtimu;
  double output_rate_hz = 100.0;      ///< 1…2000 Hz for GTIMU, 1…200 Hz for GPFPD / INSPVAXA
  TerminalImuSource imu_source = TerminalImuSource::Internal;
  double internal_imu_rate_hz = 200.0;  ///< own IMU sample rate while the output is a navigation format (1…2000)
  double latitude_rad = 0.0;          ///< the lab's latitude (earth rate, gravity; position when aligning without GNSS)
  double longitude_rad = 0.0;         ///< the lab's longitude (position when aligning without GNSS)
  double height_m = 0.0;
  /// The noise of each power-on is drawn from this seed and the GPS second the
  /// terminal first senses motion: the same start gives the same noise, a
  /// restart new noise (as a real terminal's, which never repeats).
  std::uint64_t seed = 1;
  core::ImuErrorModel imu;            ///< the terminal's own IMU
  double temperature_c = 41.0;
  /// Navigation: the IMU grade the filter expects, lever arm, alignment. Its
  /// fallback position is replaced by latitude/longitude/height above.
  TerminalNavConfig nav;
  std::string serial_number = "VT-000001";  ///< IDN reply (letters, digits, '-')
};

/// Reads {"seed", "output_format" ("GTIMU"|"GPFPD"|"INSPVAXA"), "output_rate_hz",
/// "imu_source" ("INTERNAL"|"EXTERNAL"), "internal_imu_rate_hz", "sdk_port",
/// "latitude_deg", "longitude_deg", "height_m", "temperature_c",
/// "gyro": {…}, "accel": {…} (exactly as E.json, formats::imu_error_model_from_json),
/// "filter_imu": {"gyro": {…}, "accel": {…}} (the grade the filter expects, E.json form),
/// "lever_arm_m": [x, y, z] (body frame), "gyrocompass_s", "height_hold_sigma_m"
/// (the outage height hold's 1σ, 0 = off)} into a config. Absent
/// fields keep the base's values (each error term of gyro/accel separately).
/// Throws std::invalid_argument naming the field.
VirtualTerminalConfig virtual_terminal_config_from_json(const std::string& json_text, VirtualTerminalConfig base = {});

class VirtualTerminal {
 public:
  /// Validates the config (std::invalid_argument naming the problem).
  explicit VirtualTerminal(VirtualTerminalConfig cfg);
  ~VirtualTerminal();
  VirtualTerminal(const VirtualTerminal&) = delete;
  VirtualTerminal& operator=(const VirtualTerminal&) = delete;

  void start();          ///< listen (stream and SDK ports) and accept clients (throws std::runtime_error)
  void stop() noexcept;
  int port() const;
  std::string endpoint() const;
  int sdk_port() const;
  std::string sdk_endpoint() const;

  /// The physics thread's hook: feed every plate motion step, in order.
  void on_plate_motion(const PlateMotion& m);
  /// How the terminal is mounted on the plate (the virtual fixture calls this).
  void set_mounting(core::AxisUp o);
  core::AxisUp mounting() const;

  /// The external IMU input: the simulator's increments, in time order (used while the source is EXTERNAL).
  void on_external_imu(const core::ImuIncrement& inc);
  /// The terminal's GNSS receiver: each fix at its time tag.
  void on_gnss(const GnssObservation& obs);
  /// Both handlers bound to this terminal (it must outlive the feed).
  SimulatorFeed feed();

  const VirtualTerminalConfig& config() const;
  std::uint64_t sentences_sent() const;

  /// The settings in effect (a pending SDK change shows once applied).
  TerminalImuSource imu_source() const;
  TerminalOutputFormat output_format() const;
  double output_rate_hz() const;
  /// The navigation state now (at the time of the last increment used).
  TerminalNavOutput nav_output() const;
  TerminalNavMode nav_mode() const;
  /// Called at every navigation output epoch with what is sent (also while
  /// silent), on the feeding thread under the terminal's lock: it must not
  /// call the terminal back.
  void set_nav_output_observer(std::function<void(const TerminalNavOutput&)> observer);

  /// Faults: stop talking (until cleared) / emit garbage lines between sentences.
  void set_silent(bool silent);
  void set_garbage(bool garbage);
  /// Fault: talk garbage only (until cleared). At every output epoch one junk
  /// line goes out instead of the sentence (random bytes, a checksum mismatch,
  /// a sentence cut short, one field too many, a sentence this terminal does not
  /// define), so the link keeps receiving bytes but never a valid sample — a
  /// wrong baud rate or output format looks like this. Junk is not counted in
  /// sentences_sent(). While silent, nothing is sent at all.
  void set_garbage_only(bool garbage_only);
  /// Fault: a lagging link (a serial-to-Ethernet converter's buffer, a congested
  /// network). Every byte reaches the clients `delay` of wall time after the
  /// terminal sent it, in order; at virtual speed S that is S × delay of device
  /// time, so a client that reads the table's status "now" sees samples from
  /// that far back. 0 ends the fault (what is held still goes out at its time).
  void set_link_delay(std::chrono::nanoseconds delay);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers::emulators
