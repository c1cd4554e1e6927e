// The shared phases of the table procedures (phases.hpp): each reads the
// table's status against the terminal's samples, judges every duration by the
// terminal's time tags, and names the device and the fault when it fails.
#include "navcal/server/jobs/phases.hpp"

#include <cctype>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "navcal/core/orientation.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/caltt3.hpp"
#include "navcal/drivers/device_error.hpp"

namespace navcal::server::jobs {
namespace {

using core::GpsTimeNs;
using drivers::TableAxis;

constexpr const char* kAxisNames[3] = {"x", "y", "z"};

GpsTimeNs ns_from_s(double s) { return static_cast<GpsTimeNs>(std::llround(s * 1e9)); }

std::string rate_label(double dps) {
  std::ostringstream o;
  o << (dps >= 0 ? "+" : "") << dps << " °/s";
  return o.str();
}

// CALTT-3 FAULT_CODE in words.
std::string fault_words(std::uint16_t code) {
  namespace c3 = drivers::caltt3;
  switch (code) {
    case c3::Watchdog: return "watchdog";
    case c3::EStop: return "e-stop";
    case c3::SoftLimitHit: return "soft position limit";
    case c3::OverRate: return "over-rate";
    case c3::Servo: return "servo";
    default: return "fault code " + std::to_string(code);
  }
}

// The table's status as of `smp`, while `doing`: refuses a status that is much
// older than the sample (the table stopped answering while the terminal still
// streams), so a job fails naming the table's silence rather than a symptom of it.
drivers::TurntableStatus fresh_status(ProcedureContext& ctx, const core::ImuSample& smp, const std::string& doing) {
  drivers::TurntableStatus st = ctx.table().status();  // throws once the link is lost
  constexpr std::int64_t kStaleNs = 1'500'000'000;
  if (st.host_steady_ns != 0 && smp.host_steady_ns - st.host_steady_ns > kStaleNs)
    throw drivers::DeviceError(ctx.table().name(), "no status reply for " +
                                                     std::to_string((smp.host_steady_ns - st.host_steady_ns) / 1'000'000) +
                                                     " ms while " + doing + ": the table's replies time out or have stopped");
  return st;
}

// fresh_status() of a table the step has set turning: it also refuses a table
// that stopped itself (e-stop, watchdog), naming that cause rather than its
// symptoms (an axis fault, leaving the at-rate window). Not used while waiting
// for rest before a mounting: a fault latched from an earlier job is reset
// when the step prepares the table.
[[noreturn]] void throw_estop(ProcedureContext& ctx, const std::string& doing, bool watchdog_too) {
  throw drivers::DeviceError(ctx.table().name(),
                             "e-stop active while " + doing + (watchdog_too ? " (and the watchdog tripped)" : "") +
                                   ": the hardware e-stop circuit opened or a soft e-stop was commanded, and the table "
                                   "decelerated every axis to rest; find out why, release the e-stop, then start the job again");
}

[[noreturn]] void throw_watchdog(ProcedureContext& ctx, const std::string& doing) {
  throw drivers::DeviceError(ctx.table().name(),
                             "the table's watchdog tripped while " + doing +
                                   ": it missed the station's heartbeat for longer than its watchdog time and decelerated "
                                   "every axis to rest; check the network link and the station computer's load, then start "
                                   "the job again, which resets the latched fault");
}

/// An axis fault while turning. The status words and the axis registers are read
/// apart, so an axis may show the watchdog's or the e-stop's fault code before the
/// global bit: the same cause gets the same message.
[[noreturn]] void throw_axis_fault(ProcedureContext& ctx, const drivers::AxisStatus& ax, const std::string& doing) {
  namespace c3 = drivers::caltt3;
  if (ax.fault_code == c3::Watchdog) throw_watchdog(ctx, doing);
  if (ax.fault_code == c3::EStop) throw_estop(ctx, doing, false);
  throw drivers::DeviceError(ctx.table().name(), "inner axis faulted (" + fault_words(ax.fault_code) + ") while " + doing +
                                                   ": the table stopped the axis; clear the cause, then start the job again");
}

drivers::TurntableStatus turning_status(ProcedureContext& ctx, const core::ImuSample& smp, const std::string& doing) {
  drivers::TurntableStatus st = fresh_status(ctx, smp, doing);
  if (st.estop) throw_estop(ctx, doing, st.watchdog_tripped);
  if (st.watchdog_tripped) throw_watchdog(ctx, doing);
  return st;
}

/// Whether `st` was read after `smp` arrived. The driver polls on the wall clock,
/// so at high virtual speed a status can lag the samples by seconds of device
/// time: a device-time budget is only judged on a status newer than the sample
/// that crossed it.
bool status_newer_than(const drivers::TurntableStatus& st, const core::ImuSample& smp) {
  return st.host_steady_ns >= smp.host_steady_ns;
}

std::int64_t host_steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// The first sample received at or after host time `host_ns`. The procedure may
// read samples some way behind their arrival (at high virtual speed a backlog of
// seconds of device time is normal), so "the device time when the command was
// sent" or "when the table was seen at rate" is the time tag of the first sample
// that arrived after that moment, never of one still queued from before it.
core::ImuSample sample_after(ProcedureContext& ctx, const std::string& orient, std::int64_t host_ns) {
  core::ImuSample s = ctx.next_sample(orient);
  while (s.host_steady_ns < host_ns) s = ctx.next_sample(orient);
  return s;
}

// On a device-time budget running out: when the table's last status is older than
// a few polls, the table has stopped answering, which is the failure to report.
std::string table_silence(ProcedureContext& ctx) {
  const drivers::TurntableStatus st = ctx.table().status();  // throws once the link is lost
  const std::int64_t now = host_steady_now_ns();
  constexpr std::int64_t kFreshNs = 200'000'000;  // five polls at 25 Hz
  if (st.host_steady_ns == 0 || now - st.host_steady_ns <= kFreshNs) return "";
  return " (no status reply for " + std::to_string((now - st.host_steady_ns) / 1'000'000) +
         " ms: the table's replies time out or have stopped)";
}

// Wait, by the terminal's time tags, until the inner axis is at rest.
void wait_for_rest(ProcedureContext& ctx, const std::string& orient, double timeout_s) {
  const GpsTimeNs t0 = sample_after(ctx, orient, host_steady_now_ns()).device_time_ns;
  const std::string resting = "bringing the table to rest (" + orient + " up)";
  for (;;) {
    const auto s = ctx.next_sample(orient);
    const drivers::TurntableStatus st = fresh_status(ctx, s, resting);
    const drivers::AxisStatus& ax = st.axis(TableAxis::Inner);
    if (!ax.moving && std::abs(ax.rate_radps) < core::dps_to_radps(1e-3)) return;
    if (core::seconds_between(t0, s.device_time_ns) > timeout_s && status_newer_than(st, s))
      throw drivers::DeviceError(ctx.table().name(), "inner axis did not come to rest within " +
                                                       std::to_string(static_cast<int>(timeout_s)) + " s" + table_silence(ctx));
  }
}


/// The terminal's own view of where the table is: its output about and along
/// the body axis that the step puts up, in blocks of at least 0.5 s and 20
/// samples of device time. The table's status says where the table is *now*;
/// the samples that arrive just after it may have been measured some time
/// earlier (a lagging link: a converter's buffer, a busy network, or any link at
/// high virtual speed, where 10 ms of wall time is 2 s of device time). A step's
/// window opens only once these blocks show the table where the step wants it,
/// steadily, for the settling time: then a lag cannot put samples of the
/// acceleration, of the move or of the previous mounting into the window.
class OwnView {
 public:
  /// `expect_radps`: the rate about up the step wants (its sign right-handed about
  /// up), within `level_tol_radps`; two blocks in a row must agree within
  /// `steady_tol_radps`. Each tolerance widens by four standard errors of the
  /// block means, so a noisy gyro does not hold the window shut.
  OwnView(const std::string& orient, double expect_radps, double level_tol_radps, double steady_tol_radps)
      : axis_(core::vertical_body_axis(*core::parse_axis_up(orient))),
        sign_(core::vertical_sign(*core::parse_axis_up(orient))),
        orient_(orient),
        expect_(expect_radps),
        level_tol_(level_tol_radps),
        steady_tol_(steady_tol_radps) {}

  void add(const core::ImuSample& s) {
    if (open_.n == 0) open_.t0 = s.device_time_ns;
    const double w = sign_ * s.gyro_radps[axis_];
    open_.n += 1;
    open_.sum_w += w;
    open_.sum_ww += w * w;
    open_.sum_f += sign_ * s.accel_mps2[axis_];
    if (open_.n >= kMinSamples && s.device_time_ns - open_.t0 >= kBlockNs) close_block();
  }

  /// The device time since which every block shows the table as wanted (the
  /// start of the first of two agreeing blocks), or none.
  std::optional<GpsTimeNs> steady_since() const { return since_; }

  /// What the last block showed, against what the step wants (for the error).
  std::string describe() const {
    if (!last_) return "it gave fewer than " + std::to_string(kMinSamples) + " samples";
    std::ostringstream o;
    o.precision(4);
    o << "its gyro about " << orient_ << " reads " << core::radps_to_dps(last_->mean_w) << " °/s (the step wants "
      << core::radps_to_dps(expect_) << " ± " << core::radps_to_dps(level_tol_) << " °/s, steady within "
      << core::radps_to_dps(steady_tol_) << " °/s), and the specific force along " << orient_ << " is " << last_->mean_f
      << " m/s² (about +9.8 with " << orient_ << " up: is the terminal mounted so?)";
    return o.str();
  }

 private:
  static constexpr std::int64_t kBlockNs = 500'000'000;
  static constexpr int kMinSamples = 20;
  /// Gravity along up for an axis within 25° of the vertical.
  static constexpr double kMinUpForce_mps2 = 0.9 * core::kStandardGravity_mps2;

  struct Open {
    GpsTimeNs t0 = 0;
    int n = 0;
    double sum_w = 0, sum_ww = 0, sum_f = 0;
  };
  struct Block {
    GpsTimeNs t0 = 0;
    double mean_w = 0, sem_w = 0, mean_f = 0;
    bool as_wanted = false;
  };

  void close_block() {
    Block b;
    b.t0 = open_.t0;
    const double n = open_.n;
    b.mean_w = open_.sum_w / n;
    b.sem_w = std::sqrt(std::max(0.0, open_.sum_ww / n - b.mean_w * b.mean_w) / (n - 1));
    b.mean_f = open_.sum_f / n;
    b.as_wanted = std::abs(b.mean_w - expect_) <= level_tol_ + 4 * b.sem_w && b.mean_f >= kMinUpForce_mps2;
    const bool steady = last_ && last_->as_wanted && b.as_wanted &&
                        std::abs(b.mean_w - last_->mean_w) <= steady_tol_ + 4 * std::hypot(b.sem_w, last_->sem_w);
    if (!steady)
      since_.reset();
    else if (!since_)
      since_ = last_->t0;
    last_ = b;
    open_ = {};
  }

  int axis_;
  double sign_;
  std::string orient_;
  double expect_, level_tol_, steady_tol_;
  Open open_;
  std::optional<Block> last_;
  std::optional<GpsTimeNs> since_;
};

/// Reads samples on until the table has been at least `settle_s` past
/// `t_status` (its status said it got there) and the terminal's own output has
/// shown it there, steadily, for `settle_s` too; returns the sample that opens
/// the window. `table_holds` checks the table's status against each sample
/// (a table that faults or leaves the rate or position fails the step naming
/// the table, not the terminal). Gives up, naming what the terminal shows,
/// after 60 s more.
core::ImuSample settle(ProcedureContext& ctx, const std::string& orient, OwnView& own, GpsTimeNs t_status,
                       double settle_s, const std::string& where,
                       const std::function<void(const core::ImuSample&)>& table_holds) {
  constexpr double kGiveUp_s = 60;
  const GpsTimeNs settle_ns = ns_from_s(settle_s);
  core::ImuSample smp = ctx.next_sample(orient);
  own.add(smp);
  for (;;) {
    table_holds(smp);
    const auto since = own.steady_since();
    if (smp.device_time_ns >= t_status + settle_ns && since && smp.device_time_ns >= *since + settle_ns) return smp;
    if (core::seconds_between(t_status, smp.device_time_ns) > settle_s + kGiveUp_s)
      throw drivers::DeviceError(ctx.terminal().name(),
                                 "its output did not show the table steady (" + where + ") within " +
                                     std::to_string(static_cast<int>(kGiveUp_s)) +
                                     " s of the table reporting it there: " + own.describe());
    smp = ctx.next_sample(orient);
    own.add(smp);
  }
}

std::string heading_label(double deg) {
  std::ostringstream o;
  o << deg << "°";
  return o.str();
}

void tag_step(ProcedureContext& ctx, Item item, core::TurntableTest kind, const std::string& orient, double heading_deg,
              double rate_dps, GpsTimeNs t0, GpsTimeNs t1, nlohmann::json params) {
  tag_record_step(ctx, item, std::string(core::to_string(kind)), orient, heading_deg, rate_dps, t0, t1, params.dump());
}

}  // namespace

void tag_record_step(ProcedureContext& ctx, Item item, const std::string& kind, const std::string& orientation,
                     double heading_deg, double rate_dps, GpsTimeNs t0, GpsTimeNs t1, const std::string& params_json) {
  db::StepRow step;
  step.job_id = ctx.job_id;
  step.seq = ctx.next_step_seq++;
  step.item = std::string(to_string(item));
  step.kind = kind;
  step.orientation = orientation;
  step.heading_deg = heading_deg;
  step.rate_dps = rate_dps;
  step.t_start_ns = t0;
  step.t_end_ns = t1;
  step.params_json = params_json;
  ctx.steps.add(step);
}

PromptAnswer prompt_phase(ProcedureContext& ctx, Item item, const Prompt& prompt) {
  if (ctx.skip_done_step()) return {};  // answered before the job was interrupted
  const GpsTimeNs asked = gps_time_now_ns();
  PromptAnswer a = ctx.ask(prompt);
  tag_record_step(ctx, item, "prompt", "", 0.0, 0.0, asked, std::max(asked, gps_time_now_ns()),
                  nlohmann::json{{"prompt", prompt.id}, {"answer", a.answer}}.dump());
  return a;
}

GpsTimeNs gps_time_now_ns() {
  // UTC + the 18 leap seconds GPS time has been ahead since 2017.
  constexpr std::int64_t kGpsEpochUnix_s = 315'964'800, kLeap_s = 18;
  const auto unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::system_clock::now().time_since_epoch()).count();
  return unix_ns - (kGpsEpochUnix_s - kLeap_s) * core::kNsPerSecond;
}

void mount_phase(ProcedureContext& ctx, const std::string& orient) {
  ctx.table().stop_all();
  wait_for_rest(ctx, orient, 120);
  if (ctx.station.fixture) {
    ctx.fixture().mount(*core::parse_axis_up(orient));
  } else {
    // A hardware station: the operator re-mounts the terminal while the table rests.
    std::string axis = orient;
    axis[1] = static_cast<char>(std::toupper(static_cast<unsigned char>(axis[1])));
    ctx.ask({"mount." + std::to_string(ctx.next_step_seq) + "." + orient,
             "Mount the terminal with its " + axis + " axis up on the rate table (the table is at rest), then answer \"mounted\".",
             {"mounted"}});
  }
  ctx.table().prepare(TableAxis::Inner);
}

void rate_step_phase(ProcedureContext& ctx, const RateStep& s, const PhaseProgress& progress) {
  if (ctx.skip_done_step()) {
    progress(1.0, "recorded before the interruption");
    return;
  }
  const std::string& orient = s.orientation;
  const double rate_radps = core::dps_to_radps(s.rate_dps);
  const double window_s = s.turns * 360.0 / std::abs(s.rate_dps);
  const std::string where = orient + " up, " + rate_label(s.rate_dps);
  const std::string accelerating = orient + " up, accelerating to " + rate_label(s.rate_dps);
  const std::string recording = "recording " + where;
  const std::string turns_text = std::to_string(s.turns) + (s.turns == 1 ? " turn" : " turns");
  if (ctx.check_environment) ctx.check_environment(std::string(to_string(s.item)) + " at " + where);

  progress(0.0, where + ": accelerating");
  ctx.table().run_rate(TableAxis::Inner, rate_radps, core::dps_to_radps(s.accel_dps2));

  // At rate, by the table's status, within a device-time budget.
  const GpsTimeNs t_cmd = sample_after(ctx, orient, host_steady_now_ns()).device_time_ns;
  const double reach_budget_s = 2 * std::abs(s.rate_dps) / s.accel_dps2 + 30;
  GpsTimeNs t_at = 0;
  for (;;) {
    const auto smp = ctx.next_sample(orient);
    const drivers::TurntableStatus st = turning_status(ctx, smp, accelerating);
    const drivers::AxisStatus& ax = st.axis(TableAxis::Inner);
    if (ax.at_rate && std::abs(ax.rate_radps - rate_radps) <= 1e-3 * std::abs(rate_radps) + core::dps_to_radps(0.01)) {
      // Samples queued before this status was read may predate reaching the rate.
      t_at = sample_after(ctx, orient, st.host_steady_ns).device_time_ns;
      break;
    }
    if (ax.fault) throw_axis_fault(ctx, ax, accelerating);
    if (core::seconds_between(t_cmd, smp.device_time_ns) > reach_budget_s && status_newer_than(st, smp))
      throw drivers::DeviceError(ctx.table().name(), "inner axis did not reach " + rate_label(s.rate_dps) + " within " +
                                                       std::to_string(static_cast<int>(reach_budget_s)) + " s" +
                                                       table_silence(ctx));
  }

  // Settle, then record exactly `turns` turns of device time. The terminal's own
  // output must show the rate within 10 % (its scale factor, the earth rate and
  // its bias: ±0.1 °/s) and the table's rate stability (1e-3).
  progress(0.0, where + ": settling");
  OwnView own(orient, rate_radps, 0.1 * std::abs(rate_radps) + core::dps_to_radps(0.1),
              1e-3 * std::abs(rate_radps) + core::dps_to_radps(0.01));
  const std::string settling = "settling at " + where;
  core::ImuSample smp = settle(ctx, orient, own, t_at, s.settle_s, where, [&](const core::ImuSample& at) {
    const drivers::AxisStatus ax = turning_status(ctx, at, settling).axis(TableAxis::Inner);
    if (ax.fault) throw_axis_fault(ctx, ax, settling);
    if (!ax.at_rate) throw drivers::DeviceError(ctx.table().name(), "inner axis left the at-rate window while " + settling);
  });

  progress(0.0, where + ": recording " + turns_text);
  const GpsTimeNs t0 = smp.device_time_ns;
  const GpsTimeNs t1 = t0 + ns_from_s(window_s);
  std::int64_t n = 0;
  GpsTimeNs t_last = t0;
  while (smp.device_time_ns < t1) {
    const drivers::TurntableStatus st = turning_status(ctx, smp, recording);
    const drivers::AxisStatus& ax = st.axis(TableAxis::Inner);
    if (ax.fault) throw_axis_fault(ctx, ax, recording);
    if (!ax.at_rate) throw drivers::DeviceError(ctx.table().name(), "inner axis left the at-rate window while " + recording);
    ++n;
    t_last = smp.device_time_ns;
    smp = ctx.next_sample(orient);
    progress(core::seconds_between(t0, smp.device_time_ns) / window_s, where + ": recording " + turns_text);
  }
  if (n < 3) throw drivers::DeviceError(ctx.terminal().name(), "fewer than 3 samples in the " + where + " window");
  tag_step(ctx, s.item, core::TurntableTest::Rate, orient, 0.0, s.rate_dps, t0, t_last,
           {{"turns", s.turns}, {"settle_s", s.settle_s}, {"samples", n}});
}

void dwell_phase(ProcedureContext& ctx, const Dwell& d, const PhaseProgress& progress) {
  if (ctx.skip_done_step()) {
    progress(1.0, "recorded before the interruption");
    return;
  }
  const std::string& orient = d.orientation;
  const std::string where = orient + " up, heading " + heading_label(d.heading_deg);
  const std::string moving = "turning the table to " + where;
  const std::string recording = "recording the dwell at " + where;
  if (ctx.check_environment) ctx.check_environment(std::string(to_string(d.item)) + " at " + where);

  // The table azimuth ψ is clockwise seen from above; the inner axis turns
  // counter-clockwise (right-handed about up), so its position is −ψ, taken at
  // the equivalent angle nearest where the axis is (after rate steps it may
  // stand many turns from zero, which need not be unwound).
  const double here_rad = ctx.table().status().axis(TableAxis::Inner).position_rad;
  const double target_rad = here_rad + std::remainder(-core::deg_to_rad(d.heading_deg) - here_rad, 2 * M_PI);
  progress(0.0, where + ": positioning");
  ctx.table().move_to(TableAxis::Inner, target_rad, core::dps_to_radps(d.move_rate_dps), core::dps_to_radps(d.accel_dps2));
  const GpsTimeNs t_cmd = sample_after(ctx, orient, host_steady_now_ns()).device_time_ns;
  const double reach_budget_s = 360.0 / d.move_rate_dps + 2 * d.move_rate_dps / d.accel_dps2 + 30;
  GpsTimeNs t_in = 0;
  for (;;) {
    const auto smp = ctx.next_sample(orient);
    const drivers::TurntableStatus st = turning_status(ctx, smp, moving);
    const drivers::AxisStatus& ax = st.axis(TableAxis::Inner);
    if (ax.fault) throw_axis_fault(ctx, ax, moving);
    const double err = std::remainder(ax.position_rad - target_rad, 2 * M_PI);
    if (ax.in_position && !ax.moving && std::abs(err) < core::deg_to_rad(0.001) && status_newer_than(st, smp)) {
      t_in = sample_after(ctx, orient, st.host_steady_ns).device_time_ns;
      break;
    }
    if (core::seconds_between(t_cmd, smp.device_time_ns) > reach_budget_s && status_newer_than(st, smp))
      throw drivers::DeviceError(ctx.table().name(), "inner axis did not reach " + where + " within " +
                                                       std::to_string(static_cast<int>(reach_budget_s)) + " s" +
                                                       table_silence(ctx));
  }

  // At rest by the terminal's own output: a tenth of the move rate tells rest from
  // the move (the earth rate and any gyro's bias are far below it), and two
  // blocks that agree tell it from the deceleration.
  progress(0.0, where + ": settling");
  OwnView own(orient, 0.0, 0.1 * core::dps_to_radps(d.move_rate_dps), core::dps_to_radps(0.01));
  const std::string settling = "settling at " + where;
  core::ImuSample smp = settle(ctx, orient, own, t_in, d.settle_s, where, [&](const core::ImuSample& at) {
    const drivers::AxisStatus ax = turning_status(ctx, at, settling).axis(TableAxis::Inner);
    if (ax.fault) throw_axis_fault(ctx, ax, settling);
    if (ax.moving || !ax.in_position)
      throw drivers::DeviceError(ctx.table().name(), "inner axis left its position while " + settling);
  });

  progress(0.0, recording);
  const GpsTimeNs t0 = smp.device_time_ns;
  const GpsTimeNs t1 = t0 + ns_from_s(d.dwell_s);
  std::int64_t n = 0;
  GpsTimeNs t_last = t0;
  while (smp.device_time_ns < t1) {
    const drivers::TurntableStatus st = turning_status(ctx, smp, recording);
    const drivers::AxisStatus& ax = st.axis(TableAxis::Inner);
    if (ax.fault) throw_axis_fault(ctx, ax, recording);
    if (ax.moving || !ax.in_position)
      throw drivers::DeviceError(ctx.table().name(), "inner axis left its position while " + recording);
    ++n;
    t_last = smp.device_time_ns;
    smp = ctx.next_sample(orient);
    progress(core::seconds_between(t0, smp.device_time_ns) / d.dwell_s, recording);
  }
  if (n < 3) throw drivers::DeviceError(ctx.terminal().name(), "fewer than 3 samples in the dwell at " + where);
  tag_step(ctx, d.item, d.kind, orient, d.heading_deg, 0.0, t0, t_last,
           {{"dwell_s", d.dwell_s}, {"settle_s", d.settle_s}, {"samples", n}});
}

}  // namespace navcal::server::jobs
