// Virtual CALTT-3 rate table: a libmodbus TCP server (one select() loop serving
// every client, after libmodbus's multi-client server pattern) in front of an
// axis model advanced on the VirtualClock in fixed physics steps.
//
// Threads: the server thread owns the sockets and the modbus context; the
// physics thread owns time. Both touch the model and the register mapping only
// under `mutex`; PlateMotion handlers run on the physics thread outside it.
#include "navcal/drivers/emulators/turntable_emulator.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <limits>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <optional>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/caltt3.hpp"
#include "navcal/drivers/turntable.hpp"
#include "turntable_kinematics.hpp"

namespace navcal::drivers::emulators {
namespace {

namespace c3 = caltt3;
using core::deg_to_rad;
using core::rad_to_deg;
using WallClock = std::chrono::steady_clock;

constexpr int kAxes = 3;
constexpr auto kWireOrder = c3::WordOrder::ABCD;  // the emulated table's configured word order
constexpr std::uint16_t kMinWatchdogMs = 50;
constexpr double kRestRate_radps = 1e-9;      // below this an axis counts as at rest
constexpr double kArrive_rad = 1e-9;          // position profile end: snap (jump is negligible)
constexpr double kArriveRate_radps = 1e-7;
constexpr int kMaxStepsPerLoop = 250;         // steps per hold of the mutex: keeps requests answered when behind

/// What the servo loop of one axis is doing.
enum class Motion { Hold, Rate, Position, Stopping };

struct AxisModel {
  // Hardware limits (configuration of the table, SI).
  double rate_limit_hw_radps = 0, accel_max_radps2 = 0;
  // Settings latched from the holding registers at each command.
  double rate_limit_radps = 0, accel_radps2 = 0, in_position_window_rad = 0, at_rate_window_radps = 0;
  bool soft_limits_on = false;
  double soft_lo_rad = 0, soft_hi_rad = 0;
  // State.
  bool enabled = false, homed = false, fault = false, homing = false, arrived = false;
  bool disable_at_rest = false, outside_soft_limits = false;
  std::uint16_t fault_code = c3::NoFault;
  AxisMode mode_act = AxisMode::Off;
  Motion motion = Motion::Hold;
  double pos_rad = 0;          ///< kept in double; published as f32 ° and as µ° + turns
  double servo_rate_radps = 0; ///< accel-limited servo rate (without ripple)
  double rate_radps = 0;       ///< actual rate at the end of the last step (with ripple)
  double accel_radps2_act = 0;
  double rate_target_radps = 0, pos_target_rad = 0, speed_radps = 0;
  double settle_s = 0;
  bool at_rate = false, in_position = false;
  // Servo rate ripple: two seeded tones (relative amplitude shared).
  double w1 = 0, p1 = 0, w2 = 0, p2 = 0;

  bool moving() const {
    if (!enabled) return false;
    if (std::abs(servo_rate_radps) > kRestRate_radps) return true;
    switch (motion) {
      case Motion::Hold: return false;
      case Motion::Rate: return rate_target_radps != 0.0;
      case Motion::Position: return !arrived;
      case Motion::Stopping: return true;
    }
    return false;
  }
  /// Normalised ripple shape s(t) ∈ [-1, 1] and its antiderivative.
  double ripple(double t) const { return (std::sin(w1 * t + p1) + 0.5 * std::sin(w2 * t + p2)) / 1.5; }
  double ripple_integral(double t) const { return (-std::cos(w1 * t + p1) / w1 - 0.5 * std::cos(w2 * t + p2) / w2) / 1.5; }
};

double approach(double v, double target, double max_delta) {
  if (std::abs(target - v) <= max_delta) return target;
  return target > v ? v + max_delta : v - max_delta;
}

float hr_f32(const modbus_mapping_t* m, int addr) { return c3::decode_f32(&m->tab_registers[addr], kWireOrder); }
void ir_f32(modbus_mapping_t* m, int addr, double v) { c3::encode_f32(static_cast<float>(v), kWireOrder, &m->tab_input_registers[addr]); }

std::string sys_error() { return std::strerror(errno); }

}  // namespace

struct TurntableEmulator::Impl {
  TurntableEmulatorConfig cfg;
  std::shared_ptr<const VirtualClock> clock;
  std::vector<PlateMotionHandler> handlers;

  // ---- model and registers: guarded by `mutex` ----
  mutable std::mutex mutex;
  std::array<AxisModel, kAxes> axes{};
  bool interlock_closed = false, soft_estop = false, hw_estop = false, estop_latched = false, watchdog_tripped = false;
  std::uint16_t last_seq = 0, ack_seq = 0, cmd_result = c3::Ok, heartbeat_out = 0, last_heartbeat_in = 0;
  std::uint32_t cycles = 0;
  WallClock::time_point last_heartbeat_change{};
  modbus_mapping_t* regs = nullptr;

  // ---- physics thread ----
  core::GpsTimeNs t0 = 0;
  std::int64_t step_ns = 0, step_index = 0;
  Eigen::Matrix3d C_prev = Eigen::Matrix3d::Identity();
  // The physics loop's standing-still cache: the angles of the last step, and
  // the attitude and rate last computed with the previous step at the same angles.
  std::array<double, 3> prev_pos{std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0}, rest_pos{};
  bool rest_cache_valid = false;
  Eigen::Matrix3d rest_C = Eigen::Matrix3d::Identity();
  Eigen::Vector3d rest_omega = Eigen::Vector3d::Zero();

  // ---- server thread ----
  modbus_t* ctx = nullptr;
  int listen_fd = -1;
  int wake_pipe[2] = {-1, -1};
  std::vector<int> clients;
  int bound_port = 0;

  std::atomic<bool> running{false}, stop_requested{false}, stall{false}, exceptions{false}, drop_requested{false};
  std::atomic<bool> corrupt{false};
  /// Wall time of the first physics step with every axis at rest; empty while one moves (under mutex).
  std::optional<WallClock::time_point> rest_since = WallClock::now();
  std::thread server_thread, physics_thread;
  std::atomic<int> server_waiting{0};  ///< the server thread wants `mutex` (physics lets it in)

  Impl(TurntableEmulatorConfig c, std::shared_ptr<const VirtualClock> clk) : cfg(std::move(c)), clock(std::move(clk)) {
    if (!clock) throw std::invalid_argument("turntable emulator: a VirtualClock is required");
    if (!(cfg.physics_step_s >= 1e-6 && cfg.physics_step_s <= 0.1))
      throw std::invalid_argument("turntable emulator: physics_step_s must be within 1 µs … 0.1 s");
    if (!(cfg.rate_ripple_relative >= 0 && cfg.rate_ripple_relative < 1e-2))
      throw std::invalid_argument("turntable emulator: rate_ripple_relative must be within [0, 0.01)");
    if (!(cfg.settle_time_s >= 0)) throw std::invalid_argument("turntable emulator: settle_time_s must be ≥ 0");
    if (!(cfg.at_rate_window_dps > 0) || !(cfg.in_position_window_deg > 0))
      throw std::invalid_argument("turntable emulator: at-rate and in-position windows must be positive");
    if (cfg.port < 0 || cfg.port > 65535) throw std::invalid_argument("turntable emulator: port must be within 0…65535");
    step_ns = std::llround(cfg.physics_step_s * 1e9);
    std::mt19937_64 rng(cfg.seed);
    std::uniform_real_distribution<double> phase(0.0, 2 * core::kPi), f_low(1.5, 3.5), f_high(8.0, 15.0);
    for (int i = 0; i < kAxes; ++i) {
      if (!(cfg.rate_limit_dps[i] > 0) || !(cfg.accel_limit_dps2[i] > 0))
        throw std::invalid_argument("turntable emulator: rate and acceleration limits must be positive");
      AxisModel& a = axes[i];
      a.rate_limit_hw_radps = core::dps_to_radps(cfg.rate_limit_dps[i]);
      a.accel_max_radps2 = deg_to_rad(cfg.accel_limit_dps2[i]);
      a.rate_limit_radps = a.rate_limit_hw_radps;
      a.accel_radps2 = a.accel_max_radps2;
      a.in_position_window_rad = deg_to_rad(cfg.in_position_window_deg);
      a.at_rate_window_radps = core::dps_to_radps(cfg.at_rate_window_dps);
      a.w1 = 2 * core::kPi * f_low(rng);
      a.p1 = phase(rng);
      a.w2 = 2 * core::kPi * f_high(rng);
      a.p2 = phase(rng);
    }
  }

  std::string where() const { return cfg.host + ":" + std::to_string(running ? bound_port : cfg.port); }

  // ================= model (callers hold `mutex`) =================

  bool estop_active() const { return soft_estop || hw_estop || estop_latched; }
  bool any_enabled() const {
    return std::any_of(axes.begin(), axes.end(), [](const AxisModel& a) { return a.enabled; });
  }
  bool any_moving() const {
    return std::any_of(axes.begin(), axes.end(), [](const AxisModel& a) { return a.moving(); });
  }

  void stop_axis(AxisModel& a, bool then_disable) {
    if (!a.enabled) return;
    a.homing = false;
    if (a.moving()) {
      a.motion = Motion::Stopping;
      a.disable_at_rest = a.disable_at_rest || then_disable;
    } else {
      a.motion = Motion::Hold;
      a.servo_rate_radps = 0;
      if (then_disable) disable_now(a);
    }
    a.at_rate = a.in_position = false;
    a.settle_s = 0;
  }
  void stop_all_axes(bool then_disable) {
    for (auto& a : axes) stop_axis(a, then_disable);
  }
  static void disable_now(AxisModel& a) {
    a.enabled = false;
    a.disable_at_rest = false;
    a.motion = Motion::Hold;
    a.mode_act = AxisMode::Off;
    a.servo_rate_radps = a.rate_radps = a.accel_radps2_act = 0;
    a.at_rate = a.in_position = false;
  }

  void trip_watchdog() {
    if (watchdog_tripped) return;
    watchdog_tripped = true;
    const bool disable = regs && regs->tab_registers[c3::HR_WATCHDOG_ACTION] == 1;
    for (auto& a : axes) {
      a.fault = true;
      a.fault_code = c3::Watchdog;
      stop_axis(a, disable);
    }
  }

  void enter_soft_estop() {
    soft_estop = true;
    stop_all_axes(true);
  }

  std::uint16_t watchdog_ms() const {
    const std::uint16_t v = regs ? regs->tab_registers[c3::HR_WATCHDOG_MS] : cfg.watchdog_ms;
    if (v == 0) return std::max(cfg.watchdog_ms, kMinWatchdogMs);
    return std::max(v, kMinWatchdogMs);
  }

  /// Limits and windows written by clients take effect at the next command.
  void latch_settings() {
    for (int i = 0; i < kAxes; ++i) {
      AxisModel& a = axes[i];
      const int B = c3::axis_base(i + 1);
      const double rl = hr_f32(regs, B + c3::HR_RATE_LIMIT);
      a.rate_limit_radps = (std::isfinite(rl) && rl > 0) ? std::min(core::dps_to_radps(rl), a.rate_limit_hw_radps) : a.rate_limit_hw_radps;
      const double ipw = hr_f32(regs, B + c3::HR_IN_POSITION_WINDOW);
      a.in_position_window_rad = (std::isfinite(ipw) && ipw > 0) ? deg_to_rad(ipw) : deg_to_rad(cfg.in_position_window_deg);
      const double arw = hr_f32(regs, B + c3::HR_AT_RATE_WINDOW);
      a.at_rate_window_radps = (std::isfinite(arw) && arw > 0) ? core::dps_to_radps(arw) : core::dps_to_radps(cfg.at_rate_window_dps);
      const double lo = hr_f32(regs, B + c3::HR_SOFT_LIMIT_LO), hi = hr_f32(regs, B + c3::HR_SOFT_LIMIT_HI);
      a.soft_limits_on = std::isfinite(lo) && std::isfinite(hi) && hi > lo;  // lo = hi (e.g. 0, 0): continuous rotation
      a.soft_lo_rad = deg_to_rad(lo);
      a.soft_hi_rad = deg_to_rad(hi);
    }
  }

  std::uint16_t global_command(std::uint16_t cmd) {
    switch (cmd) {
      case c3::InterlockClose:
        if (estop_active()) return c3::Rejected;
        interlock_closed = true;
        return c3::Ok;
      case c3::InterlockOpen:
        interlock_closed = false;
        stop_all_axes(false);
        return c3::Ok;
      case c3::StopAll:
        stop_all_axes(false);
        return c3::Ok;
      case c3::SoftEStop:
        enter_soft_estop();
        return c3::Ok;
      case c3::ResetFaults:
        if (hw_estop) return c3::Rejected;  // the circuit is still open
        soft_estop = estop_latched = watchdog_tripped = false;
        for (auto& a : axes) {
          a.fault = false;
          a.fault_code = c3::NoFault;
        }
        last_heartbeat_change = WallClock::now();
        return c3::Ok;
      default:
        return c3::BadCommand;
    }
  }

  /// Common refusal rules for anything that makes an axis move.
  std::uint16_t motion_allowed(const AxisModel& a) const {
    if (estop_active()) return c3::Rejected;
    if (watchdog_tripped || a.fault) return c3::Faulted;
    if (!interlock_closed || !a.enabled) return c3::NotReady;
    return c3::Ok;
  }

  /// Acceleration for a move from HR accel limit: 0 = the table's maximum; above it is clamped.
  bool latch_accel(AxisModel& a, int B) {
    const double acc = hr_f32(regs, B + c3::HR_ACCEL_LIMIT);
    if (!std::isfinite(acc) || acc < 0) return false;
    a.accel_radps2 = acc == 0 ? a.accel_max_radps2 : std::min(deg_to_rad(acc), a.accel_max_radps2);
    return true;
  }

  bool within_rate_limit(const AxisModel& a, double rate_radps) const {
    return std::abs(rate_radps) <= a.rate_limit_radps * (1 + 1e-6);
  }

  std::uint16_t axis_command(int i, std::uint16_t cmd) {
    AxisModel& a = axes[i];
    const int B = c3::axis_base(i + 1);
    switch (cmd) {
      case c3::Enable: {
        if (estop_active()) return c3::Rejected;
        if (watchdog_tripped || a.fault) return c3::Faulted;
        if (!interlock_closed) return c3::NotReady;
        if (!a.enabled) {
          if (!any_enabled()) last_heartbeat_change = WallClock::now();  // the watchdog starts now
          a.enabled = true;
          a.motion = Motion::Hold;
          a.mode_act = AxisMode::Position;
          a.servo_rate_radps = a.rate_radps = 0;
        }
        a.disable_at_rest = false;
        return c3::Ok;
      }
      case c3::Disable:
        if (a.enabled) stop_axis(a, true);
        return c3::Ok;
      case c3::Stop:
        stop_axis(a, false);
        return c3::Ok;
      case c3::Go: {
        if (auto r = motion_allowed(a); r != c3::Ok) return r;
        const auto mode = regs->tab_registers[B + c3::HR_MODE_REQ];
        const double rate_dps = hr_f32(regs, B + c3::HR_RATE_SETPOINT);
        if (!std::isfinite(rate_dps)) return c3::BadCommand;
        const double rate = core::dps_to_radps(rate_dps);
        if (mode == static_cast<std::uint16_t>(AxisMode::Rate)) {
          if (!within_rate_limit(a, rate)) return c3::LimitExceeded;
          if (!latch_accel(a, B)) return c3::BadCommand;
          a.motion = Motion::Rate;
          a.rate_target_radps = rate;
          a.mode_act = AxisMode::Rate;
        } else if (mode == static_cast<std::uint16_t>(AxisMode::Position)) {
          const double pos_deg = hr_f32(regs, B + c3::HR_POS_SETPOINT);
          if (!std::isfinite(pos_deg) || rate == 0) return c3::BadCommand;
          if (!within_rate_limit(a, rate)) return c3::LimitExceeded;
          const double target = deg_to_rad(pos_deg);
          if (a.soft_limits_on && (target < a.soft_lo_rad || target > a.soft_hi_rad)) return c3::LimitExceeded;
          if (!latch_accel(a, B)) return c3::BadCommand;
          a.motion = Motion::Position;
          a.pos_target_rad = target;
          a.speed_radps = std::abs(rate);
          a.arrived = false;
          a.homing = false;
          a.mode_act = AxisMode::Position;
        } else {
          return c3::BadCommand;  // Off or Sine: this table model has no sine-parameter registers
        }
        a.disable_at_rest = false;
        a.settle_s = 0;
        a.at_rate = a.in_position = false;
        return c3::Ok;
      }
      case c3::Home: {
        if (auto r = motion_allowed(a); r != c3::Ok) return r;
        // The index mark is at every whole turn; home to the nearest one at a quarter of the rate limit.
        a.motion = Motion::Position;
        a.pos_target_rad = std::round(a.pos_rad / (2 * core::kPi)) * 2 * core::kPi;
        a.speed_radps = 0.25 * a.rate_limit_radps;
        a.accel_radps2 = a.accel_max_radps2;
        a.arrived = false;
        a.homing = true;
        a.mode_act = AxisMode::Position;
        a.disable_at_rest = false;
        a.settle_s = 0;
        a.at_rate = a.in_position = false;
        return c3::Ok;
      }
      case c3::ResetFault:
        if (estop_active()) return c3::Rejected;
        if (watchdog_tripped) return c3::Faulted;  // needs the global ResetFaults
        a.fault = false;
        a.fault_code = c3::NoFault;
        return c3::Ok;
      default:
        return c3::BadCommand;
    }
  }

  /// One command transaction: the client wrote the command registers, then a new CMD_SEQ.
  std::uint16_t execute_transaction() {
    latch_settings();
    std::uint16_t result = c3::Ok;
    bool any = false;
    if (std::uint16_t g = regs->tab_registers[c3::HR_GLOBAL_CMD]; g != 0) {
      regs->tab_registers[c3::HR_GLOBAL_CMD] = 0;  // self-clearing: 0 reads back as "executed"
      any = true;
      result = global_command(g);
    }
    for (int i = 0; i < kAxes; ++i) {
      const int reg = c3::axis_base(i + 1) + c3::HR_AXIS_CMD;
      if (std::uint16_t c = regs->tab_registers[reg]; c != 0) {
        regs->tab_registers[reg] = 0;
        any = true;
        if (result == c3::Ok) result = axis_command(i, c);
      }
    }
    return any ? result : static_cast<std::uint16_t>(c3::BadCommand);
  }

  /// After every served request: heartbeat bookkeeping and new command transactions.
  void after_request() {
    const std::uint16_t hb = regs->tab_registers[c3::HR_HEARTBEAT_IN];
    if (hb != last_heartbeat_in) {
      last_heartbeat_in = hb;
      last_heartbeat_change = WallClock::now();
    }
    const std::uint16_t seq = regs->tab_registers[c3::HR_CMD_SEQ];
    if (seq != last_seq) {
      last_seq = seq;
      cmd_result = execute_transaction();
      ack_seq = seq;
    }
  }

  std::uint16_t device_state() const {
    if (estop_active()) return static_cast<std::uint16_t>(TableState::EStop);
    if (watchdog_tripped || std::any_of(axes.begin(), axes.end(), [](const AxisModel& a) { return a.fault; }))
      return static_cast<std::uint16_t>(TableState::Fault);
    if (any_moving()) return static_cast<std::uint16_t>(TableState::Moving);
    if (interlock_closed && any_enabled()) return static_cast<std::uint16_t>(TableState::Ready);
    return static_cast<std::uint16_t>(TableState::Idle);
  }

  /// Input registers from the model, so that every read is current.
  void publish() {
    std::uint16_t* ir = regs->tab_input_registers;
    ir[c3::IR_MAP_VERSION] = c3::kMapVersion;
    ir[c3::IR_DEVICE_STATE] = device_state();
    std::uint16_t gs = c3::RemoteEnabled;
    if (interlock_closed) gs |= c3::InterlockClosed;
    if (estop_active()) gs |= c3::EStopActive;
    if (watchdog_tripped) gs |= c3::WatchdogTripped;
    ir[c3::IR_GLOBAL_STATUS] = gs;
    std::uint16_t gf = c3::NoFault;
    if (watchdog_tripped) gf = c3::Watchdog;
    else if (estop_active()) gf = c3::EStop;
    else
      for (const auto& a : axes)
        if (a.fault) { gf = a.fault_code; break; }
    ir[c3::IR_GLOBAL_FAULT] = gf;
    ir[c3::IR_CMD_ACK_SEQ] = ack_seq;
    ir[c3::IR_CMD_RESULT] = cmd_result;
    ir[c3::IR_HEARTBEAT_OUT] = heartbeat_out;
    c3::encode_u32(cycles, kWireOrder, &ir[c3::IR_CYCLE_COUNT]);
    ir[c3::IR_NUM_AXES] = kAxes;
    for (int i = 0; i < kAxes; ++i) {
      const AxisModel& a = axes[i];
      const int B = c3::axis_base(i + 1);
      ir[B + c3::IR_MODE_ACT] = static_cast<std::uint16_t>(a.mode_act);
      std::uint16_t st = 0;
      if (a.enabled) st |= c3::Enabled;
      if (a.moving()) st |= c3::Moving;
      if (a.in_position) st |= c3::InPosition;
      if (a.at_rate) st |= c3::AtRate;
      if (a.homed) st |= c3::Homed;
      if (a.fault) st |= c3::Fault;
      if (a.outside_soft_limits) st |= c3::SoftLimit;
      ir[B + c3::IR_AXIS_STATUS] = st;
      ir[B + c3::IR_FAULT_CODE] = a.fault_code;
      const double pos_deg = rad_to_deg(a.pos_rad);
      ir_f32(regs, B + c3::IR_ACT_POSITION, pos_deg);
      ir_f32(regs, B + c3::IR_ACT_RATE, core::radps_to_dps(a.rate_radps));
      ir_f32(regs, B + c3::IR_ACT_ACCEL, rad_to_deg(a.accel_radps2_act));
      ir_f32(regs, B + c3::IR_POSITION_ERROR, a.motion == Motion::Position ? rad_to_deg(a.pos_target_rad - a.pos_rad) : 0.0);
      // Full resolution: µ° within the turn [0, 360e6) and whole turns (floor).
      double turns = std::floor(pos_deg / 360.0);
      std::int64_t udeg = std::llround((pos_deg - turns * 360.0) * 1e6);
      if (udeg >= 360'000'000) { udeg -= 360'000'000; turns += 1; }
      if (udeg < 0) { udeg += 360'000'000; turns -= 1; }
      c3::encode_i32(static_cast<std::int32_t>(udeg), kWireOrder, &ir[B + c3::IR_POSITION_UDEG]);
      c3::encode_i32(static_cast<std::int32_t>(turns), kWireOrder, &ir[B + c3::IR_POSITION_TURNS]);
    }
  }

  void step_axis(AxisModel& a, double dt, double t_start_s, double t_end_s) {
    if (!a.enabled) {  // servo off: the brake holds the axis
      a.servo_rate_radps = a.rate_radps = a.accel_radps2_act = 0;
      return;
    }
    const double v0 = a.servo_rate_radps;
    double v1 = v0;
    const Motion m = a.motion;
    switch (m) {
      case Motion::Hold: v1 = 0; break;
      case Motion::Rate: v1 = approach(v0, a.rate_target_radps, a.accel_radps2 * dt); break;
      case Motion::Stopping: v1 = approach(v0, 0.0, a.accel_max_radps2 * dt); break;
      case Motion::Position: {
        // Trapezoidal profile as a time-optimal rate command: cruise at the move's speed,
        // brake on v = √(2·a·d), and a linear tail (time constant τ) so the end is smooth.
        const double d = a.pos_target_rad - a.pos_rad;
        const double tau = std::max(10 * dt, 0.01);
        const double v_cmd = std::min({a.speed_radps, std::sqrt(2 * a.accel_radps2 * std::abs(d)), std::abs(d) / tau});
        v1 = approach(v0, std::copysign(v_cmd, d), a.accel_radps2 * dt);
        break;
      }
    }
    double dpos = 0.5 * (v0 + v1) * dt;  // exact for the piecewise-linear servo rate
    double rate_end = v1;
    if (m == Motion::Rate && cfg.rate_ripple_relative > 0) {
      const double A = cfg.rate_ripple_relative;
      dpos += A * 0.5 * (v0 + v1) * (a.ripple_integral(t_end_s) - a.ripple_integral(t_start_s));
      rate_end = v1 * (1 + A * a.ripple(t_end_s));
    }
    a.pos_rad += dpos;
    a.servo_rate_radps = v1;
    a.rate_radps = rate_end;
    a.accel_radps2_act = (v1 - v0) / dt;

    if (m == Motion::Stopping && v1 == 0) {
      a.motion = Motion::Hold;
      if (a.disable_at_rest) disable_now(a);
    }
    if (m == Motion::Position && !a.arrived && std::abs(a.pos_target_rad - a.pos_rad) < kArrive_rad &&
        std::abs(v1) < kArriveRate_radps) {
      a.pos_rad = a.pos_target_rad;
      a.servo_rate_radps = a.rate_radps = 0;
      a.arrived = true;
      if (a.homing) {
        a.homed = true;
        a.homing = false;
      }
    }
    // Soft limits: moving outward beyond a limit faults the axis and brakes it.
    a.outside_soft_limits = a.soft_limits_on && (a.pos_rad < a.soft_lo_rad || a.pos_rad > a.soft_hi_rad);
    if (a.outside_soft_limits && a.enabled && !a.fault &&
        ((a.pos_rad < a.soft_lo_rad && a.servo_rate_radps < 0) || (a.pos_rad > a.soft_hi_rad && a.servo_rate_radps > 0))) {
      a.fault = true;
      a.fault_code = c3::SoftLimitHit;
      stop_axis(a, false);
    }
    // Settling: the bit is set once the axis has stayed inside its window for settle_time_s.
    bool inside = false;
    if (a.motion == Motion::Rate) inside = std::abs(a.rate_radps - a.rate_target_radps) <= a.at_rate_window_radps;
    else if (a.motion == Motion::Position)
      inside = std::abs(a.pos_target_rad - a.pos_rad) <= a.in_position_window_rad && std::abs(a.rate_radps) <= a.at_rate_window_radps;
    a.settle_s = inside ? a.settle_s + dt : 0.0;
    const bool settled = inside && a.settle_s >= cfg.settle_time_s;
    a.at_rate = settled && a.motion == Motion::Rate;
    a.in_position = settled && a.motion == Motion::Position;
  }

  Eigen::Matrix3d plate_attitude() const {
    return turntable_kinematics::plate_to_enu(axes[0].pos_rad, axes[1].pos_rad, axes[2].pos_rad);
  }

  // ================= threads =================

  void physics_loop() {
    std::vector<PlateMotion> motions;
    const double dt = static_cast<double>(step_ns) * 1e-9;
    while (!stop_requested) {
      const core::GpsTimeNs now = clock->now();
      motions.clear();
      int steps = 0;
      {
        std::lock_guard lock(mutex);
        ++heartbeat_out;
        if (!watchdog_tripped && any_enabled() &&
            WallClock::now() - last_heartbeat_change > std::chrono::milliseconds(watchdog_ms()))
          trip_watchdog();
        while (steps < kMaxStepsPerLoop && t0 + (step_index + 1) * step_ns <= now) {
          const double ts = static_cast<double>(step_index * step_ns) * 1e-9;
          ++step_index;
          const double te = static_cast<double>(step_index * step_ns) * 1e-9;
          for (auto& a : axes) step_axis(a, dt, ts, te);
          ++cycles;
          ++steps;
          if (!handlers.empty()) {
            PlateMotion pm;
            pm.t = t0 + step_index * step_ns;
            pm.dt_s = dt;
            // At rest the angles repeat, and so do the attitude and the rate
            // (pure functions of them): reuse the last step's, bit for bit.
            const std::array<double, 3> pos{axes[0].pos_rad, axes[1].pos_rad, axes[2].pos_rad};
            if (!(rest_cache_valid && pos == rest_pos && pos == prev_pos)) {
              pm.C_plate_n = plate_attitude();
              pm.omega_np_p_radps = turntable_kinematics::mean_body_rate(C_prev, pm.C_plate_n, dt);
              rest_cache_valid = pos == prev_pos;  // C_prev and C equal: the rate of standing still
              rest_pos = pos;
              rest_C = pm.C_plate_n;
              rest_omega = pm.omega_np_p_radps;
            } else {
              pm.C_plate_n = rest_C;
              pm.omega_np_p_radps = rest_omega;
            }
            prev_pos = pos;
            C_prev = pm.C_plate_n;
            motions.push_back(pm);
          }
        }
        const bool rest = std::all_of(axes.begin(), axes.end(), [](const AxisModel& a) { return a.rate_radps == 0.0; });
        if (!rest) rest_since.reset();
        else if (!rest_since) rest_since = WallClock::now();
      }
      for (const auto& pm : motions)
        for (const auto& h : handlers) h(pm);
      if (steps < kMaxStepsPerLoop) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      } else {
        // Behind the clock (high virtual speed, loaded machine): a request waiting for
        // the mutex goes first, or std::mutex would let this loop take it again at once.
        for (int spin = 0; server_waiting.load() > 0 && spin < 10'000; ++spin) std::this_thread::yield();
      }
    }
  }

  void close_client(int fd, bool count_as_drop) {
    ::close(fd);
    clients.erase(std::remove(clients.begin(), clients.end(), fd), clients.end());
    if (count_as_drop) {
      // A connection lost while the table moves is a safety event (DESIGN.md).
      std::lock_guard lock(mutex);
      if (any_moving()) trip_watchdog();
    }
  }

  /// Serve one request from `fd`. Returns false when the connection is gone.
  bool serve_one(int fd, std::uint8_t* query) {
    modbus_set_socket(ctx, fd);
    const int n = modbus_receive(ctx, query);
    if (n == 0) return true;   // not for us
    if (n < 0) return false;   // closed by the peer, or a broken frame
    if (stall) return true;    // swallow it: the client times out
    if (exceptions) return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_SLAVE_OR_SERVER_FAILURE) >= 0;
    if (corrupt) {
      // A frame that is whole (its MBAP length is right, so the stream stays in step)
      // but answers another transaction, with a byte count that fits no request.
      const std::uint8_t r[9] = {query[0], static_cast<std::uint8_t>(query[1] + 1), 0, 0, 0, 3, query[6], query[7], 0xFF};
      return ::send(fd, r, sizeof r, MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof r);
    }
    ++server_waiting;
    std::lock_guard lock(mutex);
    --server_waiting;
    publish();
    const int rc = modbus_reply(ctx, query, n, regs);
    after_request();
    return rc >= 0;
  }

  void server_loop() {
    std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
    while (!stop_requested) {
      if (drop_requested.exchange(false)) {
        const auto all = clients;
        for (int fd : all) close_client(fd, true);
      }
      fd_set rd;
      FD_ZERO(&rd);
      FD_SET(listen_fd, &rd);
      FD_SET(wake_pipe[0], &rd);
      int max_fd = std::max(listen_fd, wake_pipe[0]);
      for (int fd : clients) {
        FD_SET(fd, &rd);
        max_fd = std::max(max_fd, fd);
      }
      timeval tv{0, 200'000};
      const int rc = ::select(max_fd + 1, &rd, nullptr, nullptr, &tv);
      if (rc < 0) {
        if (errno == EINTR) continue;
        break;
      }
      if (rc == 0) continue;
      if (FD_ISSET(wake_pipe[0], &rd)) {
        char buf[64];
        while (::read(wake_pipe[0], buf, sizeof buf) > 0) {
        }
      }
      if (FD_ISSET(listen_fd, &rd)) {
        const int fd = ::accept4(listen_fd, nullptr, nullptr, SOCK_CLOEXEC);
        if (fd >= 0) {
          if (fd >= FD_SETSIZE) {
            ::close(fd);  // select() cannot watch it
          } else {
            const int one = 1;
            ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            clients.push_back(fd);
          }
        }
      }
      const auto ready = clients;
      for (int fd : ready)
        if (FD_ISSET(fd, &rd) && !serve_one(fd, query.data())) close_client(fd, true);
    }
  }

  void wake() {
    if (wake_pipe[1] >= 0) {
      const char c = 1;
      [[maybe_unused]] auto n = ::write(wake_pipe[1], &c, 1);
    }
  }

  void release_resources() {
    for (int fd : clients) ::close(fd);
    clients.clear();
    if (listen_fd >= 0) ::close(listen_fd);
    listen_fd = -1;
    for (int& p : wake_pipe) {
      if (p >= 0) ::close(p);
      p = -1;
    }
    if (ctx) {
      modbus_set_socket(ctx, -1);  // its sockets are closed above
      modbus_free(ctx);
      ctx = nullptr;
    }
    std::lock_guard lock(mutex);
    if (regs) modbus_mapping_free(regs);
    regs = nullptr;
  }

  void init_holding_registers() {
    std::uint16_t* hr = regs->tab_registers;
    hr[c3::HR_WATCHDOG_MS] = cfg.watchdog_ms;
    hr[c3::HR_WATCHDOG_ACTION] = 0;  // 0: brake and hold, 1: brake and disable
    for (int i = 0; i < kAxes; ++i) {
      const int B = c3::axis_base(i + 1);
      c3::encode_f32(static_cast<float>(cfg.accel_limit_dps2[i]), kWireOrder, &hr[B + c3::HR_ACCEL_LIMIT]);
      c3::encode_f32(static_cast<float>(cfg.rate_limit_dps[i]), kWireOrder, &hr[B + c3::HR_RATE_LIMIT]);
      c3::encode_f32(static_cast<float>(cfg.in_position_window_deg), kWireOrder, &hr[B + c3::HR_IN_POSITION_WINDOW]);
      c3::encode_f32(static_cast<float>(cfg.at_rate_window_dps), kWireOrder, &hr[B + c3::HR_AT_RATE_WINDOW]);
    }
  }

  void start() {
    if (running) throw std::logic_error("turntable emulator " + where() + ": already started");
    stop_requested = false;
    drop_requested = false;
    ctx = modbus_new_tcp(cfg.host.c_str(), cfg.port);
    if (!ctx) throw std::runtime_error("turntable emulator " + where() + ": cannot create a Modbus context (" + sys_error() + ")");
    modbus_set_indication_timeout(ctx, 1, 0);  // a started frame must complete within 1 s
    {
      std::lock_guard lock(mutex);
      regs = modbus_mapping_new(0, 0, c3::kHoldingRegisterCount, c3::kInputRegisterCount);
      if (regs) init_holding_registers();
      last_seq = ack_seq = 0;
      last_heartbeat_in = 0;
      last_heartbeat_change = WallClock::now();
    }
    if (!regs) {
      release_resources();
      throw std::runtime_error("turntable emulator " + where() + ": cannot allocate the register map");
    }
    listen_fd = modbus_tcp_listen(ctx, 16);
    if (listen_fd < 0) {
      const std::string err = sys_error();
      release_resources();
      throw std::runtime_error("turntable emulator " + where() + ": cannot listen (" + err + ")");
    }
    sockaddr_in addr{};
    socklen_t len = sizeof addr;
    if (::getsockname(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
      const std::string err = sys_error();
      release_resources();
      throw std::runtime_error("turntable emulator " + where() + ": cannot read the bound port (" + err + ")");
    }
    bound_port = ntohs(addr.sin_port);
    if (::pipe2(wake_pipe, O_CLOEXEC | O_NONBLOCK) != 0) {
      const std::string err = sys_error();
      release_resources();
      throw std::runtime_error("turntable emulator " + where() + ": cannot create the wake-up pipe (" + err + ")");
    }
    t0 = clock->now();
    step_index = 0;
    {
      std::lock_guard lock(mutex);
      C_prev = plate_attitude();
      prev_pos[0] = std::numeric_limits<double>::quiet_NaN();
      rest_cache_valid = false;
    }
    running = true;
    server_thread = std::thread([this] { server_loop(); });
    physics_thread = std::thread([this] { physics_loop(); });
  }

  void stop() noexcept {
    stop_requested = true;
    wake();
    if (server_thread.joinable()) server_thread.join();
    if (physics_thread.joinable()) physics_thread.join();
    release_resources();
    running = false;
  }
};

TurntableEmulator::TurntableEmulator(TurntableEmulatorConfig cfg, std::shared_ptr<const VirtualClock> clock)
    : impl_(std::make_unique<Impl>(std::move(cfg), std::move(clock))) {}

TurntableEmulator::~TurntableEmulator() { stop(); }

void TurntableEmulator::start() { impl_->start(); }
void TurntableEmulator::stop() noexcept { impl_->stop(); }
int TurntableEmulator::port() const { return impl_->running ? impl_->bound_port : impl_->cfg.port; }
std::string TurntableEmulator::endpoint() const { return impl_->cfg.host + ":" + std::to_string(port()); }

void TurntableEmulator::on_motion(PlateMotionHandler h) {
  if (impl_->running) throw std::logic_error("turntable emulator " + endpoint() + ": register motion handlers before start()");
  if (h) impl_->handlers.push_back(std::move(h));
}

void TurntableEmulator::inject(TableFault f) {
  switch (f) {
    case TableFault::DropConnections:
      impl_->drop_requested = true;
      impl_->wake();
      break;
    case TableFault::StallReplies: impl_->stall = true; break;
    case TableFault::ModbusException: impl_->exceptions = true; break;
    case TableFault::CorruptReplies: impl_->corrupt = true; break;
    case TableFault::SoftEStop: {
      std::lock_guard lock(impl_->mutex);
      impl_->enter_soft_estop();
      break;
    }
    case TableFault::HardwareEStop: {
      std::lock_guard lock(impl_->mutex);
      impl_->hw_estop = impl_->estop_latched = true;  // latched until ResetFaults after the circuit closes
      impl_->stop_all_axes(true);
      break;
    }
    case TableFault::WatchdogExpiry: {
      std::lock_guard lock(impl_->mutex);
      impl_->trip_watchdog();  // as if the heartbeat had been late: latched until ResetFaults
      break;
    }
  }
}

void TurntableEmulator::clear(TableFault f) {
  switch (f) {
    case TableFault::DropConnections: break;  // a one-shot event: nothing stays active
    case TableFault::StallReplies: impl_->stall = false; break;
    case TableFault::ModbusException: impl_->exceptions = false; break;
    case TableFault::CorruptReplies: impl_->corrupt = false; break;
    case TableFault::WatchdogExpiry: break;  // latched in the table: reset with GLOBAL_CMD 5
    case TableFault::SoftEStop: {
      std::lock_guard lock(impl_->mutex);
      impl_->soft_estop = false;
      break;
    }
    case TableFault::HardwareEStop: {
      std::lock_guard lock(impl_->mutex);
      impl_->hw_estop = false;  // the circuit closes; the e-stop stays latched until ResetFaults
      break;
    }
  }
}

TurntableEmulator::AxisTruth TurntableEmulator::axis_truth(int axis_index_0_inner) const {
  if (axis_index_0_inner < 0 || axis_index_0_inner >= kAxes)
    throw std::out_of_range("turntable emulator: axis index must be 0 (inner), 1 (middle) or 2 (outer)");
  std::lock_guard lock(impl_->mutex);
  const AxisModel& a = impl_->axes[axis_index_0_inner];
  return {a.pos_rad, a.rate_radps};
}

std::optional<std::chrono::steady_clock::time_point> TurntableEmulator::at_rest_since() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->rest_since;
}

}  // namespace navcal::drivers::emulators
