#pragma once
// The three-axis rate table, as procedures see it. SI units (rad, rad/s,
// rad/s²). Implementations: ModbusTurntable (CALTT-3 over libmodbus).
#include <array>
#include <cstdint>
#include <string>

namespace navcal::drivers {

enum class TableAxis { Inner = 1, Middle = 2, Outer = 3 };

/// CALTT-3 DEVICE_STATE.
enum class TableState : std::uint16_t { Off = 0, Idle = 1, Ready = 2, Moving = 3, Fault = 4, EStop = 5 };

/// CALTT-3 MODE_REQ / MODE_ACT.
enum class AxisMode : std::uint16_t { Off = 0, Position = 1, Rate = 2, Sine = 3 };

struct AxisStatus {
  AxisMode mode = AxisMode::Off;
  bool enabled = false, moving = false, in_position = false, at_rate = false, homed = false, fault = false;
  std::uint16_t fault_code = 0;
  double position_rad = 0;      ///< from the i32 µ° + turns registers (full resolution)
  double rate_radps = 0;
  double accel_radps2 = 0;
  double position_error_rad = 0;
};

struct TurntableStatus {
  TableState state = TableState::Off;
  std::uint16_t global_status = 0;   ///< GLOBAL_STATUS bits (interlock closed, e-stop, watchdog, …)
  std::uint16_t global_fault = 0;
  bool interlock_closed = false;
  bool estop = false;                ///< hardware or soft e-stop active
  bool watchdog_tripped = false;
  std::uint32_t cycle_count = 0;
  /// Host monotonic clock (steady_clock, ns) when this status was read from the
  /// table; 0 when it never was. Lets a caller see that replies have stopped
  /// before the driver's three failed polls declare the link lost.
  std::int64_t host_steady_ns = 0;
  std::array<AxisStatus, 3> axes{};  ///< index 0 inner, 1 middle, 2 outer
  const AxisStatus& axis(TableAxis a) const& { return axes[static_cast<int>(a) - 1]; }
  /// On a temporary (`table.status().axis(…)`) a copy: a reference would dangle.
  AxisStatus axis(TableAxis a) const&& { return axes[static_cast<int>(a) - 1]; }
};

/// Link state of a driver: LinkLost is latched until reconnect() succeeds.
enum class LinkState { Disconnected, Connected, LinkLost };

class Turntable {
 public:
  virtual ~Turntable() = default;

  /// Human-readable identity used in messages ("turntable 127.0.0.1:1502").
  virtual std::string name() const = 0;

  /// Connect, read state, send STOP first, start the heartbeat/poll thread.
  virtual void connect() = 0;
  virtual LinkState link_state() const = 0;
  /// Latest status from the poll thread; throws DeviceError when the link is lost.
  virtual TurntableStatus status() const = 0;

  /// Close the interlock, reset faults, enable an axis. Throw DeviceError on refusal.
  virtual void prepare(TableAxis axis) = 0;
  /// Rate mode at `rate_radps` with acceleration limit `accel_radps2`. Reads the
  /// axis' rate limit from the table (§6.3.1: inner 400, middle 250, outer 180 °/s)
  /// and checks the rate and the table's state before anything is sent.
  virtual void run_rate(TableAxis axis, double rate_radps, double accel_radps2) = 0;
  /// Position mode to `position_rad` at up to `rate_radps`, accelerating at up to
  /// `accel_radps2`. Reads the rate and soft position limits from the table and
  /// checks them and the table's state before anything is sent.
  virtual void move_to(TableAxis axis, double position_rad, double rate_radps, double accel_radps2) = 0;
  /// Decelerate every axis to rest. Never throws; safe to call on any path.
  virtual void stop_all() noexcept = 0;

  /// The axis' rate limit [rad/s] as configured on the table.
  virtual double rate_limit_radps(TableAxis axis) const = 0;
};

/// Stops the table when it leaves scope, on every exit path (exceptions included).
class TableSafeGuard {
 public:
  explicit TableSafeGuard(Turntable& t) : t_(t) {}
  ~TableSafeGuard() { t_.stop_all(); }
  TableSafeGuard(const TableSafeGuard&) = delete;
  TableSafeGuard& operator=(const TableSafeGuard&) = delete;

 private:
  Turntable& t_;
};

}  // namespace navcal::drivers
