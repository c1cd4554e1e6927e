#pragma once
// Virtual three-axis rate table: a libmodbus TCP server implementing the
// CALTT-3 register map (DESIGN.md), with acceleration-limited axis motion,
// settling, heartbeat watchdog (wall clock), and fault injection.
//
// Physics runs on a VirtualClock in fixed steps on its own thread; after each
// step every registered PlateMotionHandler is called (the virtual terminal
// senses the plate this way). Gimbal chain: C_plate_n = Rz(outer)·Rx(middle)·Rz(inner),
// rotations right-handed about ENU "up"/"east" axes, so with middle = 0 both the
// inner and the outer axis are vertical and a positive rate is counter-clockwise
// seen from above.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "navcal/drivers/emulators/plate_motion.hpp"
#include "navcal/drivers/emulators/virtual_clock.hpp"

namespace navcal::drivers::emulators {

struct TurntableEmulatorConfig {
  std::string host = "127.0.0.1";
  int port = 0;                 ///< 0 = pick a free port (see port())
  double physics_step_s = 1e-3; ///< simulated time per physics step
  double rate_limit_dps[3] = {400.0, 250.0, 180.0};  ///< inner, middle, outer (§6.3.1)
  double accel_limit_dps2[3] = {1000.0, 500.0, 300.0};
  double rate_ripple_relative = 2e-6;   ///< servo rate ripple (well inside §6.3.1.2 c)
  double settle_time_s = 0.2;           ///< after reaching a setpoint before at-rate / in-position
  double at_rate_window_dps = 0.01;
  double in_position_window_deg = 0.0005;
  std::uint16_t watchdog_ms = 1000;     ///< default WATCHDOG_MS
  std::uint64_t seed = 1;
};

/// Faults the emulator can be told to produce (tests, the fault panel).
enum class TableFault {
  DropConnections,  ///< close every client socket now
  StallReplies,     ///< stop answering requests (until cleared)
  ModbusException,  ///< answer the next requests with SERVER_DEVICE_FAILURE (until cleared)
  CorruptReplies,   ///< answer with whole frames for the wrong transaction (until cleared)
  SoftEStop,        ///< as if GLOBAL_CMD 4 had been written
  HardwareEStop,    ///< the e-stop circuit opens (until cleared)
  WatchdogExpiry,   ///< the heartbeat watchdog trips now, as if the client's heartbeat were late (latched)
};

class TurntableEmulator {
 public:
  TurntableEmulator(TurntableEmulatorConfig cfg, std::shared_ptr<const VirtualClock> clock);
  ~TurntableEmulator();
  TurntableEmulator(const TurntableEmulator&) = delete;
  TurntableEmulator& operator=(const TurntableEmulator&) = delete;

  /// Bind, listen and start the server and physics threads. Throws std::runtime_error.
  void start();
  void stop() noexcept;
  int port() const;
  std::string endpoint() const;  ///< "127.0.0.1:PORT"

  /// Register a sensor; call before start().
  void on_motion(PlateMotionHandler h);

  void inject(TableFault f);
  void clear(TableFault f);

  /// Snapshot for tests and the station's status: per-axis actual position [rad] and rate [rad/s].
  struct AxisTruth { double position_rad, rate_radps; };
  AxisTruth axis_truth(int axis_index_0_inner) const;
  /// Host steady time since which every axis has been at rest (rate exactly 0);
  /// empty while any axis turns. Lets a test time how soon the table stopped.
  std::optional<std::chrono::steady_clock::time_point> at_rest_since() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers::emulators
