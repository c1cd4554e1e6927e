#pragma once
// Virtual GNSS/INS joint simulator: a GSIM/1 server (DESIGN.md "Simulator") on a
// shared VirtualClock, with the simulated IMU's serial output on a second TCP
// port and an in-process feed for the virtual terminal.
//
// GSIM/1: TCP, one JSON object per line (UTF-8, "\n"-terminated, ≤ 1 MiB).
//   request  {"id": <number|string>, "cmd": "<COMMAND>", …arguments}
//   reply    {"id": …, "ok": true,  "state": "<state>", "data": {…}}
//            {"id": …, "ok": false, "state": "<state>", "error": "<what and why>"}
//   events   {"event": "state", "state": "running", "code": 5, "t_ns": …}   (every client)
//            {"event": "pps", "t_ns": …, "gps_week": …, "gps_tow_s": …}     (SUBSCRIBE pps)
//            {"event": "truth", "t_ns": …, "lat_rad", "lon_rad", "height_m",
//             "ve_mps", "vn_mps", "vu_mps", "heading_rad", "pitch_rad", "roll_rad"} (SUBSCRIBE truth)
//            {"event": "gnss", "t_ns": …, "lat_rad", "lon_rad", "height_m", "ve_mps", "vn_mps", "vu_mps",
//             "sigma_e_m", "sigma_n_m", "sigma_u_m", "sigma_vel_mps", "solution": "dgnss"|"rtk-fixed",
//             "satellites", "pdop"}   (SUBSCRIBE gnss): each fix the receiver makes from the RF and hands
//             the terminal (the antenna's position, lever arm and errors applied); none while < 4 satellites
//   Doubles are written in their shortest exact form (std::to_chars), so truth
//   read back is bit-identical to core::generate_truth.
// Commands (state names as SimState's to_string):
//   IDN                     → data {"idn"}
//   STATUS                  → data {"state", "code", "t_ns", "start_ns", "duration_s", "systems": {GPS…: bool},
//                                   "satellites_off", "power_offset_db", "satellites", "pdop"}
//   LOAD {"scenario": S.json object, "start_ns"?: int}      in none|ready|ended → loading → ready.
//                           Resets the RF: every system and satellite on, 0 dB.
//   IMU_CONFIG {"rate_hz", "format": "gtimu"|"binary", "baud", "error_model"?: E.json object,
//               "seed"?, "mounting"?: 3×3 rows (C_b_s), "sync_delay_us"?}       in none|ready|ended
//   GNSS_CONFIG {"rate_hz", "grade": "dgnss"|"rtk", "sigma_h_m"?, "sigma_v_m"?, "sigma_vel_mps"?,
//                "correlation_time_s"?, "lever_arm_b_m"?: [3], "seed"?}            in none|ready|ended
//   ARM                     ready → arming → armed
//   RUN                     armed → running; scenario time then runs with the clock
//   STOP                    running|armed|arming|paused → ended; accepted (no change) otherwise
//   SIGNAL {"system": "ALL"|"GPS"|"BDS"|"GLONASS"|"GALILEO" | "satellite": "G05", "on": bool, "at_ns"?: int}
//                           now, or (at_ns, armed or running) timed for a scenario time not yet produced:
//                           → data {"at_ns", "timed": changes pending}; it takes effect exactly there
//   POWER {"offset_db"}     −40…+60 dB about the nominal −130 dBm (§6.3.2: −170…−70 dBm)
//   GET_TIME                → data {"t_ns", "gps_week", "gps_tow_s"}
//   SUBSCRIBE {"truth"?: bool, "pps"?: bool, "gnss"?: bool}   per connection; state events go to everyone
// A command refused in the current state names it ("RUN needs state armed,
// simulator is ready"); malformed JSON, wrong types, unknown commands or fields
// get an error reply naming the problem and the connection stays usable.
//
// The sky (a documented simple model, not an almanac): a fixed set of visible
// satellites, GPS G02 G05 G07 G09 G13 G15 G20 G24 G29, BDS C01 C03 C06 C08 C11 C14
// C19 C22 C27 C33, GLONASS R01 R07 R08 R14 R17 R22 R23, Galileo E02 E07 E11 E19 E24
// E30 E33 E36. The receiver uses every visible satellite whose system and
// satellite are on, while the power is above the tracking threshold; with
// n used, PDOP = 2·√(8/n). Fewer than 4 → no fix (the outage).
// Power model: carrier-to-noise C/N0 = 45 dB-Hz + offset. Above nominal (offset
// ≥ 0) fixes are as configured; below it the position and velocity σ scale by
// 10^(−offset/20) (the amplitude); below −15 dB (C/N0 < 30 dB-Hz) nothing is
// tracked and no fix is produced.
// GNSS errors per ENU axis: position first-order Gauss–Markov with the
// configured σ (σ_h east and north, σ_v up) and correlation time (0 = white),
// started from its stationary distribution; velocity white. A fix reports the σ
// in effect as its 1σ; solution Dgnss or RtkFixed by grade.
// IMU: the truth at the IMU rate (its own TruthGenerator), true increments
// rotated by C_b_s into the sensor axes, then ImuSynthesizer (model, seed).
// Time tag = end of interval + sync delay. The IMU port paces bytes as a serial
// line of the configured baud (10 bits a byte): a frame is released when its
// last byte would have left the line; IMU_CONFIG refuses a rate the line cannot
// carry (rate × frame bytes × 10 > baud; binary frames are 76 bytes, $GTIMU lines
// are counted at their longest for |ω| < 1000 °/s and |f| < 100 g).
// Threads: an io thread serves both ports; a producer thread advances the
// scenario (the feed and truth handlers run on it).
// Back-pressure: while more than 1 MiB waits to be sent (to the clients, and
// by the terminal the feed serves), the producer waits for the readers, up to
// 5 s at a time (a client that stops reading is dropped at its 64 MiB backlog
// cap). Scenario time (GET_TIME, STATUS, when a SIGNAL or POWER change takes
// effect) is the time produced so far: the clock's, unless readers hold the
// producer back, so a client's view and the simulator's agree at any speed.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/emulators/simulator_feed.hpp"
#include "navcal/drivers/emulators/virtual_clock.hpp"
#include "navcal/drivers/nav_simulator.hpp"

namespace navcal::drivers::emulators {

struct GsimEmulatorConfig {
  std::string host = "127.0.0.1";
  int port = 0;       ///< GSIM/1 control port; 0 = pick a free port (see port())
  int imu_port = 0;   ///< IMU serial-output port; 0 = pick a free port; −1 = none
  std::string idn = "navcal,GSIM-1 virtual simulator,0,1.0";
  double truth_rate_hz = 200.0;  ///< the truth record's rate (§7.2.5.1 e)
};

/// Faults the emulator can be told to produce (tests, the fault panel).
enum class SimFault {
  DropConnections,  ///< close every client socket (control and IMU) now
  StallReplies,     ///< stop answering requests (until cleared); events keep flowing
  CorruptFrames,    ///< garbage lines between replies/events, junk bytes on the IMU port (until cleared)
  EndEarly,         ///< end the running scenario now (→ ended)
};

struct GsimEmulatorCounters {
  std::uint64_t requests = 0, errors = 0;
  std::uint64_t truth_epochs = 0, imu_samples = 0, gnss_fixes = 0, pps = 0;
  std::uint64_t slow_clients_dropped = 0;  ///< clients more than the backlog cap behind
};

class GsimEmulator {
 public:
  GsimEmulator(GsimEmulatorConfig cfg, std::shared_ptr<const VirtualClock> clock);
  ~GsimEmulator();
  GsimEmulator(const GsimEmulator&) = delete;
  GsimEmulator& operator=(const GsimEmulator&) = delete;

  /// Handlers are called from the producer thread, in time order; set them before start().
  void set_feed(SimulatorFeed feed);
  void on_truth(std::function<void(const core::NavEpoch&)> handler);

  /// Bind, listen and start the server and producer threads. Throws std::runtime_error.
  void start();
  void stop() noexcept;
  int port() const;
  int imu_port() const;
  std::string endpoint() const;      ///< "127.0.0.1:PORT"
  std::string imu_endpoint() const;

  void inject(SimFault f);
  void clear(SimFault f);

  /// Snapshot (tests, the station's status panel).
  SimStatus status() const;
  SimImuConfig imu_config() const;
  SimGnssConfig gnss_config() const;
  GsimEmulatorCounters counters() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers::emulators
