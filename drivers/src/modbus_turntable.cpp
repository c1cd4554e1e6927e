// CALTT-3 driver over libmodbus TCP. SI inside; degrees and °/s only where
// values cross the register boundary.
//
// Locking: `ctx_mutex` is held for exactly one Modbus transaction, so the poll
// thread's heartbeat interleaves with a command's acknowledgement polling;
// `cmd_mutex` serialises command transactions (write registers, bump CMD_SEQ,
// wait for CMD_ACK_SEQ).
#include "navcal/drivers/modbus_turntable.hpp"

#include <modbus/modbus.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <thread>

#include "navcal/core/units.hpp"
#include "navcal/drivers/device_error.hpp"

namespace navcal::drivers {
namespace {

namespace c3 = caltt3;
using Clock = std::chrono::steady_clock;

constexpr auto kAckDeadline = std::chrono::milliseconds(500);
constexpr auto kAckPollInterval = std::chrono::milliseconds(2);
constexpr int kGlobalBlock = 10;  // IR 0..9
constexpr int kAxisBlock = 16;    // IR B+0..B+15
/// §6.3.1 rate limits [°/s] (inner, middle, outer), used when the table reports none.
constexpr double kDefaultRateLimit_dps[3] = {400.0, 250.0, 180.0};

/// Outcome of one Modbus transaction; `error` is libmodbus's text for errno.
struct Io {
  bool ok = true;
  std::string error;
};

std::string fmt(const char* f, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, a);
  return buf;
}

const char* axis_name(TableAxis a) {
  switch (a) {
    case TableAxis::Inner: return "inner";
    case TableAxis::Middle: return "middle";
    case TableAxis::Outer: return "outer";
  }
  return "unknown";
}

int axis_index(TableAxis a) {
  const int n = static_cast<int>(a);
  if (n < 1 || n > 3) throw std::invalid_argument("turntable: axis must be inner, middle or outer");
  return n - 1;
}

const char* result_meaning(std::uint16_t r) {
  switch (r) {
    case c3::Rejected: return "rejected in the table's present state (e-stop active or hardware e-stop circuit open)";
    case c3::NotReady: return "not ready (interlock open or axis not enabled; call prepare())";
    case c3::LimitExceeded: return "a limit was exceeded (rate limit or soft position limit)";
    case c3::Faulted: return "the table is faulted (reset faults, e.g. with prepare(), after clearing the cause)";
    case c3::BadCommand: return "bad command (unsupported mode or invalid setpoint)";
    default: return "unknown result code";
  }
}

const char* fault_meaning(std::uint16_t code) {
  switch (code) {
    case c3::NoFault: return "none";
    case c3::Watchdog: return "watchdog";
    case c3::EStop: return "e-stop";
    case c3::SoftLimitHit: return "soft position limit";
    case c3::OverRate: return "over-rate";
    case c3::Servo: return "servo";
    default: return "unknown";
  }
}

}  // namespace

struct ModbusTurntable::Impl {
  ModbusTurntableConfig cfg;
  std::string device;  // "turntable HOST:PORT"

  mutable std::mutex ctx_mutex;
  modbus_t* ctx = nullptr;
  std::timed_mutex cmd_mutex;

  mutable std::mutex status_mutex;
  TurntableStatus latest{};
  std::string lost_reason;
  std::atomic<LinkState> link{LinkState::Disconnected};
  // Written under cmd_mutex (connect, before every move), read by rate_limit_radps() from any thread.
  std::array<std::atomic<double>, 3> rate_limit_radps{core::dps_to_radps(kDefaultRateLimit_dps[0]), core::dps_to_radps(kDefaultRateLimit_dps[1]),
                                         core::dps_to_radps(kDefaultRateLimit_dps[2])};
  std::uint16_t heartbeat = 0;

  std::thread poller;
  std::mutex poll_mutex;
  std::condition_variable poll_cv;
  bool poll_stop = false;

  explicit Impl(ModbusTurntableConfig c) : cfg(std::move(c)), device("turntable " + cfg.host + ":" + std::to_string(cfg.port)) {
    if (!(cfg.poll_hz >= 1 && cfg.poll_hz <= 1000)) throw std::invalid_argument(device + ": poll_hz must be within 1…1000");
    if (cfg.response_timeout_ms <= 0) throw std::invalid_argument(device + ": response_timeout_ms must be positive");
    if (cfg.failures_to_link_lost < 1) throw std::invalid_argument(device + ": failures_to_link_lost must be ≥ 1");
  }

  // ---------------- Modbus transactions ----------------

  static void set_timeouts(modbus_t* c, int ms) {
    const auto sec = static_cast<std::uint32_t>(ms / 1000), usec = static_cast<std::uint32_t>((ms % 1000) * 1000);
    modbus_set_response_timeout(c, sec, usec);
    modbus_set_byte_timeout(c, sec, usec);
  }

  /// A connected context with the driver's timeouts, or nullptr and the reason.
  modbus_t* open(std::string& error, int timeout_ms) const {
    modbus_t* c = modbus_new_tcp(cfg.host.c_str(), cfg.port);
    if (!c) {
      error = modbus_strerror(errno);
      return nullptr;
    }
    modbus_set_slave(c, cfg.unit_id);
    set_timeouts(c, timeout_ms);
    if (modbus_connect(c) != 0) {
      error = modbus_strerror(errno);
      modbus_free(c);
      return nullptr;
    }
    return c;
  }

  void close_ctx() {
    std::lock_guard lock(ctx_mutex);
    if (ctx) {
      modbus_close(ctx);
      modbus_free(ctx);
      ctx = nullptr;
    }
  }

  template <class F>
  Io transact(F&& f) {
    std::lock_guard lock(ctx_mutex);
    if (!ctx) return {false, "not connected"};
    if (f(ctx) < 0) {
      Io io{false, modbus_strerror(errno)};
      modbus_flush(ctx);  // a late reply must not be taken for the next one
      return io;
    }
    return {};
  }
  Io read_input(int addr, int n, std::uint16_t* out) {
    return transact([&](modbus_t* c) { return modbus_read_input_registers(c, addr, n, out); });
  }
  Io read_holding(int addr, int n, std::uint16_t* out) {
    return transact([&](modbus_t* c) { return modbus_read_registers(c, addr, n, out); });
  }
  Io write(int addr, int n, const std::uint16_t* v) {
    return transact([&](modbus_t* c) { return modbus_write_registers(c, addr, n, v); });
  }
  Io write1(int addr, std::uint16_t v) {
    return transact([&](modbus_t* c) { return modbus_write_register(c, addr, v); });
  }

  // ---------------- status ----------------

  TurntableStatus decode(const std::uint16_t* g, const std::array<std::array<std::uint16_t, kAxisBlock>, 3>& ax) const {
    const auto o = cfg.word_order;
    TurntableStatus s;
    s.state = static_cast<TableState>(g[c3::IR_DEVICE_STATE]);
    s.global_status = g[c3::IR_GLOBAL_STATUS];
    s.global_fault = g[c3::IR_GLOBAL_FAULT];
    s.interlock_closed = (s.global_status & c3::InterlockClosed) != 0;
    s.estop = (s.global_status & c3::EStopActive) != 0;
    s.watchdog_tripped = (s.global_status & c3::WatchdogTripped) != 0;
    s.cycle_count = c3::decode_u32(&g[c3::IR_CYCLE_COUNT], o);
    for (int i = 0; i < 3; ++i) {
      const std::uint16_t* r = ax[i].data();
      AxisStatus& a = s.axes[i];
      a.mode = static_cast<AxisMode>(r[c3::IR_MODE_ACT]);
      const std::uint16_t bits = r[c3::IR_AXIS_STATUS];
      a.enabled = bits & c3::Enabled;
      a.moving = bits & c3::Moving;
      a.in_position = bits & c3::InPosition;
      a.at_rate = bits & c3::AtRate;
      a.homed = bits & c3::Homed;
      a.fault = bits & c3::Fault;
      a.fault_code = r[c3::IR_FAULT_CODE];
      // Full resolution from µ° within the turn and whole turns (f32 ° cannot hold 0.36″ at 360°).
      const double udeg = c3::decode_i32(&r[c3::IR_POSITION_UDEG], o);
      const double turns = c3::decode_i32(&r[c3::IR_POSITION_TURNS], o);
      a.position_rad = core::deg_to_rad(turns * 360.0 + udeg * 1e-6);
      a.rate_radps = core::dps_to_radps(c3::decode_f32(&r[c3::IR_ACT_RATE], o));
      a.accel_radps2 = core::deg_to_rad(c3::decode_f32(&r[c3::IR_ACT_ACCEL], o));
      a.position_error_rad = core::deg_to_rad(c3::decode_f32(&r[c3::IR_POSITION_ERROR], o));
    }
    return s;
  }

  /// Read every status register (one global and three per-axis blocks) into `out`.
  Io read_status(TurntableStatus& out) {
    std::uint16_t g[kGlobalBlock];
    std::array<std::array<std::uint16_t, kAxisBlock>, 3> ax{};
    if (Io io = read_input(0, kGlobalBlock, g); !io.ok) return io;
    for (int i = 0; i < 3; ++i)
      if (Io io = read_input(c3::axis_base(i + 1), kAxisBlock, ax[i].data()); !io.ok) return io;
    out = decode(g, ax);
    out.host_steady_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
    return {};
  }

  TurntableStatus refresh_status(const char* doing) {
    TurntableStatus s;
    if (Io io = read_status(s); !io.ok) throw DeviceError(device, std::string("cannot read the status before ") + doing + " (" + io.error + ")");
    std::lock_guard lock(status_mutex);
    latest = s;
    return s;
  }

  // ---------------- link ----------------

  void ensure_link() const {
    switch (link.load()) {
      case LinkState::Connected: return;
      case LinkState::Disconnected: throw DeviceError(device, "not connected (call connect())");
      case LinkState::LinkLost: {
        std::lock_guard lock(status_mutex);
        throw DeviceError(device, lost_reason + "; check the table and the network, then reconnect()");
      }
    }
  }

  void poll_loop() {
    const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / cfg.poll_hz));
    int failures = 0;
    auto next = Clock::now();
    for (;;) {
      next += period;
      ++heartbeat;
      TurntableStatus s;
      Io io = write1(c3::HR_HEARTBEAT_IN, heartbeat);
      if (io.ok) io = read_status(s);
      if (io.ok) {
        failures = 0;
        std::lock_guard lock(status_mutex);
        latest = s;
      } else if (++failures >= cfg.failures_to_link_lost) {
        {
          std::lock_guard lock(status_mutex);
          lost_reason = "link lost after " + std::to_string(failures) + " failed polls (" + io.error + ")";
        }
        link = LinkState::LinkLost;  // latched: only reconnect() leaves it
        return;
      }
      std::unique_lock lock(poll_mutex);
      if (poll_cv.wait_until(lock, next, [this] { return poll_stop; })) return;
      if (Clock::now() > next + period) next = Clock::now();  // fell behind: do not burst
    }
  }

  void start_poller() {
    {
      std::lock_guard lock(poll_mutex);
      poll_stop = false;
    }
    poller = std::thread([this] { poll_loop(); });
  }

  void stop_poller() {
    {
      std::lock_guard lock(poll_mutex);
      poll_stop = true;
    }
    poll_cv.notify_all();
    if (poller.joinable()) poller.join();
  }

  // ---------------- commands ----------------

  /// Command transaction: `write_regs` writes the command registers, then a new
  /// CMD_SEQ is written and CMD_ACK_SEQ/CMD_RESULT are polled until acknowledged.
  template <class W>
  void command(const std::string& what, W&& write_regs) {
    if (Io io = write_regs(); !io.ok) throw DeviceError(device, what + " failed (" + io.error + ")");
    std::uint16_t seq = 0;
    if (Io io = read_holding(c3::HR_CMD_SEQ, 1, &seq); !io.ok) throw DeviceError(device, what + " failed (" + io.error + ")");
    seq = static_cast<std::uint16_t>(seq + 1);
    if (seq == 0) seq = 1;  // 0 is the power-up value
    if (Io io = write1(c3::HR_CMD_SEQ, seq); !io.ok) throw DeviceError(device, what + " failed (" + io.error + ")");
    const auto deadline = Clock::now() + kAckDeadline;
    for (;;) {
      std::uint16_t ack[2];
      if (Io io = read_input(c3::IR_CMD_ACK_SEQ, 2, ack); !io.ok) throw DeviceError(device, what + " failed (" + io.error + ")");
      if (ack[0] == seq) {
        if (ack[1] != c3::Ok) throw DeviceError(device, what + " refused by the table: " + result_meaning(ack[1]));
        return;
      }
      if (Clock::now() > deadline)
        throw DeviceError(device, what + ": the table did not acknowledge command " + std::to_string(seq) + " within " +
                                      std::to_string(kAckDeadline.count()) + " ms");
      std::this_thread::sleep_for(kAckPollInterval);
    }
  }

  void global_command(std::uint16_t cmd, const std::string& what) {
    command(what, [&] { return write1(c3::HR_GLOBAL_CMD, cmd); });
  }

  void axis_command(TableAxis axis, std::uint16_t cmd, const std::string& what) {
    command(what, [&] { return write1(c3::axis_base(static_cast<int>(axis)) + c3::HR_AXIS_CMD, cmd); });
  }

  /// The table refuses these too; checking first gives the operator the reason.
  void check_ready_for_motion(TableAxis axis, const char* doing) {
    const TurntableStatus s = refresh_status(doing);
    const AxisStatus& a = s.axis(axis);
    const std::string ax = std::string(axis_name(axis)) + " axis";
    if (s.estop) throw DeviceError(device, std::string("cannot ") + doing + ": e-stop is active (release it, then reset faults with prepare())");
    if (s.watchdog_tripped) throw DeviceError(device, std::string("cannot ") + doing + ": watchdog fault latched (reset faults with prepare())");
    if (a.fault)
      throw DeviceError(device, std::string("cannot ") + doing + ": " + ax + " is faulted (" + fault_meaning(a.fault_code) +
                                    "; reset faults with prepare())");
    if (!s.interlock_closed) throw DeviceError(device, std::string("cannot ") + doing + ": the interlock is open (call prepare())");
    if (!a.enabled) throw DeviceError(device, std::string("cannot ") + doing + ": " + ax + " is not enabled (call prepare())");
  }

  /// The axis' rate limit and soft position limits as the table holds them now
  /// (read before every move: an operator may change them on the table).
  struct AxisLimits {
    double rate_limit_radps = 0;
    bool soft_limits_on = false;  ///< lo < hi; lo = hi (e.g. 0, 0) is continuous rotation
    double soft_lo_rad = 0, soft_hi_rad = 0;
  };
  AxisLimits read_limits(TableAxis axis) {
    const int i = axis_index(axis);
    const int B = c3::axis_base(i + 1);
    std::uint16_t rl[2], sl[4];
    Io io = read_holding(B + c3::HR_RATE_LIMIT, 2, rl);
    if (io.ok) io = read_holding(B + c3::HR_SOFT_LIMIT_LO, 4, sl);
    if (!io.ok) throw DeviceError(device, std::string("cannot read the ") + axis_name(axis) + " axis' limits (" + io.error + ")");
    AxisLimits l;
    const double dps = c3::decode_f32(rl, cfg.word_order);
    l.rate_limit_radps = core::dps_to_radps(std::isfinite(dps) && dps > 0 ? dps : kDefaultRateLimit_dps[i]);
    rate_limit_radps[i] = l.rate_limit_radps;
    const double lo = c3::decode_f32(&sl[0], cfg.word_order), hi = c3::decode_f32(&sl[2], cfg.word_order);
    l.soft_limits_on = std::isfinite(lo) && std::isfinite(hi) && hi > lo;
    l.soft_lo_rad = core::deg_to_rad(lo);
    l.soft_hi_rad = core::deg_to_rad(hi);
    return l;
  }

  void check_rate(TableAxis axis, double rate_radps) const {
    const double limit = rate_limit_radps[axis_index(axis)];
    if (!std::isfinite(rate_radps))
      throw DeviceError(device, std::string(axis_name(axis)) + " axis: the requested rate is not a number");
    if (std::abs(rate_radps) > limit * (1 + 1e-9))
      throw DeviceError(device, std::string(axis_name(axis)) + " axis: requested rate " + fmt("%.3f", core::radps_to_dps(rate_radps)) +
                                    " °/s exceeds the table's rate limit of " + fmt("%.3f", core::radps_to_dps(limit)) + " °/s");
  }

  /// connect() and reconnect(): connect, identify, read state, STOP first, then configure and poll.
  void establish() {
    stop_poller();
    close_ctx();
    std::string error;
    modbus_t* c = open(error, cfg.response_timeout_ms);
    if (!c) throw DeviceError(device, "cannot connect (" + error + ")");
    {
      std::lock_guard lock(ctx_mutex);
      ctx = c;
    }
    try {
      std::uint16_t id[c3::IR_NUM_AXES + 1];
      if (Io io = read_input(0, c3::IR_NUM_AXES + 1, id); !io.ok)
        throw DeviceError(device, "cannot read the map version (" + io.error + ")");
      if (id[c3::IR_MAP_VERSION] != c3::kMapVersion)
        throw DeviceError(device, "the table speaks CALTT-3 map version " + std::to_string(id[c3::IR_MAP_VERSION]) +
                                      ", this driver needs version " + std::to_string(c3::kMapVersion));
      if (id[c3::IR_NUM_AXES] != 3)
        throw DeviceError(device, "the table reports " + std::to_string(id[c3::IR_NUM_AXES]) + " axes, this driver needs 3");
      refresh_status("sending STOP");
      global_command(c3::StopAll, "STOP on connect");
      for (int i = 0; i < 3; ++i) {
        std::uint16_t r[2];
        if (Io io = read_holding(c3::axis_base(i + 1) + c3::HR_RATE_LIMIT, 2, r); !io.ok)
          throw DeviceError(device, "cannot read the rate limits (" + io.error + ")");
        const double dps = c3::decode_f32(r, cfg.word_order);
        rate_limit_radps[i] = core::dps_to_radps(std::isfinite(dps) && dps > 0 ? dps : kDefaultRateLimit_dps[i]);
      }
      // The table brakes when our heartbeat stops for this long: twelve poll periods,
      // at least 500 ms (480 ms at 25 Hz). When the link itself fails (exception or
      // corrupt replies, so no STOP can get through) the watchdog is what stops the
      // table; three failed polls (120 ms) declare the link lost, so the table is
      // braking some 400 ms later.
      const auto watchdog_ms = static_cast<std::uint16_t>(std::max(500.0, std::ceil(12'000.0 / cfg.poll_hz)));
      if (Io io = write1(c3::HR_WATCHDOG_MS, watchdog_ms); !io.ok)
        throw DeviceError(device, "cannot set the watchdog (" + io.error + ")");
    } catch (...) {
      close_ctx();
      throw;
    }
    link = LinkState::Connected;
    start_poller();
  }

  /// Last resort after link loss: GLOBAL_CMD = STOP and a new CMD_SEQ in one request.
  static bool raw_stop(modbus_t* c) {
    std::uint16_t seq = 0;
    if (modbus_read_registers(c, c3::HR_CMD_SEQ, 1, &seq) < 0) return false;
    seq = static_cast<std::uint16_t>(seq + 1);
    if (seq == 0) seq = 1;
    const std::uint16_t regs[2] = {c3::StopAll, seq};
    return modbus_write_registers(c, c3::HR_GLOBAL_CMD, 2, regs) == 2;
  }
};

ModbusTurntable::ModbusTurntable(ModbusTurntableConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}

ModbusTurntable::~ModbusTurntable() {
  impl_->stop_poller();
  impl_->close_ctx();
}

std::string ModbusTurntable::name() const { return impl_->device; }

void ModbusTurntable::connect() {
  std::lock_guard lock(impl_->cmd_mutex);
  if (impl_->link == LinkState::Connected) return;
  impl_->establish();
}

void ModbusTurntable::reconnect() {
  std::lock_guard lock(impl_->cmd_mutex);
  impl_->establish();
}

LinkState ModbusTurntable::link_state() const { return impl_->link; }

TurntableStatus ModbusTurntable::status() const {
  impl_->ensure_link();
  std::lock_guard lock(impl_->status_mutex);
  return impl_->latest;
}

void ModbusTurntable::prepare(TableAxis axis) {
  axis_index(axis);
  std::lock_guard lock(impl_->cmd_mutex);
  impl_->ensure_link();
  const std::string ax = std::string(axis_name(axis)) + " axis";
  impl_->global_command(c3::ResetFaults, "reset faults");
  impl_->global_command(c3::InterlockClose, "close the interlock");
  impl_->axis_command(axis, c3::Enable, "enable the " + ax);
}

void ModbusTurntable::run_rate(TableAxis axis, double rate_radps, double accel_radps2) {
  const int i = axis_index(axis);
  std::lock_guard lock(impl_->cmd_mutex);
  impl_->ensure_link();
  impl_->read_limits(axis);
  impl_->check_rate(axis, rate_radps);
  const std::string ax = std::string(axis_name(axis)) + " axis";
  if (!(accel_radps2 > 0) || !std::isfinite(accel_radps2))
    throw DeviceError(impl_->device, ax + ": the acceleration limit must be positive (got " + fmt("%.3f", core::rad_to_deg(accel_radps2)) + " °/s²)");
  impl_->check_ready_for_motion(axis, "run at rate");
  const int B = c3::axis_base(i + 1);
  const auto o = impl_->cfg.word_order;
  const std::string what = ax + " rate " + fmt("%.3f", core::radps_to_dps(rate_radps)) + " °/s";
  impl_->command(what, [&] {
    std::uint16_t r[4];
    c3::encode_f32(static_cast<float>(core::radps_to_dps(rate_radps)), o, &r[0]);
    c3::encode_f32(static_cast<float>(core::rad_to_deg(accel_radps2)), o, &r[2]);
    Io io = impl_->write(B + c3::HR_RATE_SETPOINT, 4, r);
    if (io.ok) io = impl_->write1(B + c3::HR_MODE_REQ, static_cast<std::uint16_t>(AxisMode::Rate));
    if (io.ok) io = impl_->write1(B + c3::HR_AXIS_CMD, c3::Go);
    return io;
  });
}

void ModbusTurntable::move_to(TableAxis axis, double position_rad, double rate_radps, double accel_radps2) {
  const int i = axis_index(axis);
  std::lock_guard lock(impl_->cmd_mutex);
  impl_->ensure_link();
  const std::string ax = std::string(axis_name(axis)) + " axis";
  if (!std::isfinite(position_rad)) throw DeviceError(impl_->device, ax + ": the requested position is not a number");
  if (!(std::abs(rate_radps) > 0)) throw DeviceError(impl_->device, ax + ": a move needs a positive rate");
  if (!(accel_radps2 > 0) || !std::isfinite(accel_radps2))
    throw DeviceError(impl_->device, ax + ": the acceleration limit must be positive (got " + fmt("%.3f", core::rad_to_deg(accel_radps2)) + " °/s²)");
  const Impl::AxisLimits lim = impl_->read_limits(axis);
  impl_->check_rate(axis, rate_radps);
  if (lim.soft_limits_on && (position_rad < lim.soft_lo_rad || position_rad > lim.soft_hi_rad))
    throw DeviceError(impl_->device, ax + ": target " + fmt("%.6f", core::rad_to_deg(position_rad)) + "° is outside the soft limits " +
                                         fmt("%.6f", core::rad_to_deg(lim.soft_lo_rad)) + "° … " + fmt("%.6f", core::rad_to_deg(lim.soft_hi_rad)) + "°");
  impl_->check_ready_for_motion(axis, "move");
  const int B = c3::axis_base(i + 1);
  const auto o = impl_->cfg.word_order;
  const std::string what = ax + " move to " + fmt("%.6f", core::rad_to_deg(position_rad)) + "° at " +
                           fmt("%.3f", core::radps_to_dps(std::abs(rate_radps))) + " °/s";
  impl_->command(what, [&] {
    // Position setpoint, rate setpoint and acceleration limit: six contiguous registers.
    std::uint16_t r[6];
    c3::encode_f32(static_cast<float>(core::rad_to_deg(position_rad)), o, &r[0]);
    c3::encode_f32(static_cast<float>(core::radps_to_dps(std::abs(rate_radps))), o, &r[2]);
    c3::encode_f32(static_cast<float>(core::rad_to_deg(accel_radps2)), o, &r[4]);
    Io io = impl_->write(B + c3::HR_POS_SETPOINT, 6, r);
    if (io.ok) io = impl_->write1(B + c3::HR_MODE_REQ, static_cast<std::uint16_t>(AxisMode::Position));
    if (io.ok) io = impl_->write1(B + c3::HR_AXIS_CMD, c3::Go);
    return io;
  });
}

void ModbusTurntable::stop_all() noexcept {
  try {
    Impl& d = *impl_;
    // Do not wait long behind a command in flight: the ctx mutex still serialises the wire.
    std::unique_lock lock(d.cmd_mutex, std::defer_lock);
    [[maybe_unused]] const bool have = lock.try_lock_for(std::chrono::milliseconds(600));
    if (d.link == LinkState::Connected) {
      try {
        d.global_command(c3::StopAll, "STOP");
        return;
      } catch (...) {
        // fall through to the best-effort paths
      }
    }
    {
      std::lock_guard ctx_lock(d.ctx_mutex);
      if (d.ctx && Impl::raw_stop(d.ctx)) return;
      if (d.ctx) modbus_flush(d.ctx);
    }
    if (d.link == LinkState::Disconnected && !d.ctx) return;  // never connected: nothing to stop
    std::string error;
    if (modbus_t* c = d.open(error, d.cfg.response_timeout_ms)) {
      Impl::raw_stop(c);
      modbus_close(c);
      modbus_free(c);
    }
  } catch (...) {
    // stop_all() is called on every exit path: it must not throw
  }
}

double ModbusTurntable::rate_limit_radps(TableAxis axis) const { return impl_->rate_limit_radps[axis_index(axis)]; }

}  // namespace navcal::drivers
