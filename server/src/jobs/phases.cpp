// The shared phases of the table procedures (phases.hpp): each reads the
// table's status against the terminal's samples, judges every duration by the
// terminal's time tags, and names the device and the fault when it fails.
#include "navcal/server/jobs/phases.hpp"

#include <cctype>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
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

  // Settle, then record exactly `turns` turns of device time.
  progress(0.0, where + ": settling");
  core::ImuSample smp = ctx.next_sample(orient);
  while (smp.device_time_ns < t_at + ns_from_s(s.settle_s)) smp = ctx.next_sample(orient);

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

  progress(0.0, where + ": settling");
  core::ImuSample smp = ctx.next_sample(orient);
  while (smp.device_time_ns < t_in + ns_from_s(d.settle_s)) smp = ctx.next_sample(orient);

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
