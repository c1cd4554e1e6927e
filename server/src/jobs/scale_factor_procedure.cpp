// Gyro scale factor on the rate table (SPEC §7.2.2). For each orientation the
// terminal is mounted with that body axis up along the inner axis; the table
// turns at +r and −r for each rate r; after at-rate and settling, samples are
// averaged over a whole number of turns by the terminal's own time tags (so the
// horizontal earth rate and cross-axis couplings average out), and the input
// rate about the sensitive axis is Ω = s·(ω_table + ω_ie·sinφ), s = ±1 for the
// axis pointing up or down.
#include <chrono>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "navcal/core/orientation.hpp"
#include "navcal/core/scale_factor.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/caltt3.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/server/jobs/procedure.hpp"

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

// Device-time budget of one rate step, for progress and time-outs.
double step_seconds(const ScaleFactorParams& p, double rate_dps) {
  const double turns = turns_for(rate_dps, p.min_record_s);
  return 2 * rate_dps / p.accel_dps2 + p.settle_s + turns * 360.0 / rate_dps;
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
  drivers::TurntableStatus st = ctx.table.status();  // throws once the link is lost
  constexpr std::int64_t kStaleNs = 1'500'000'000;
  if (st.host_steady_ns != 0 && smp.host_steady_ns - st.host_steady_ns > kStaleNs)
    throw drivers::DeviceError(ctx.table.name(), "no status reply for " +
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
  throw drivers::DeviceError(ctx.table.name(),
                             "e-stop active while " + doing + (watchdog_too ? " (and the watchdog tripped)" : "") +
                                   ": the hardware e-stop circuit opened or a soft e-stop was commanded, and the table "
                                   "decelerated every axis to rest; find out why, release the e-stop, then start the job again");
}

[[noreturn]] void throw_watchdog(ProcedureContext& ctx, const std::string& doing) {
  throw drivers::DeviceError(ctx.table.name(),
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
  throw drivers::DeviceError(ctx.table.name(), "inner axis faulted (" + fault_words(ax.fault_code) + ") while " + doing +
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
  const drivers::TurntableStatus st = ctx.table.status();  // throws once the link is lost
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
      throw drivers::DeviceError(ctx.table.name(), "inner axis did not come to rest within " +
                                                       std::to_string(static_cast<int>(timeout_s)) + " s" + table_silence(ctx));
  }
}

nlohmann::json budget_json(const core::UncertaintyBudget& b, double scale) {
  nlohmann::json comps = nlohmann::json::array();
  for (const auto& c : b.components()) {
    comps.push_back({{"name", c.name},
                     {"type", c.type == core::UncertaintyType::A ? "A" : "B"},
                     {"standard_uncertainty", c.standard_uncertainty},
                     {"sensitivity", c.sensitivity},
                     {"contribution", c.contribution() * scale},
                     {"dof", std::isfinite(c.degrees_of_freedom) ? nlohmann::json(c.degrees_of_freedom) : nlohmann::json(nullptr)}});
  }
  const double nu = b.effective_degrees_of_freedom();
  return {{"components", comps},
          {"combined_standard_uncertainty", b.combined_standard_uncertainty() * scale},
          {"effective_dof", std::isfinite(nu) ? nlohmann::json(nu) : nlohmann::json(nullptr)},
          {"k", b.coverage_factor()},
          {"U", b.expanded_uncertainty() * scale}};
}

db::ResultRow row(const std::string& axis, const std::string& q, double value, const std::string& unit,
                  const core::UncertaintyBudget& b, double scale) {
  db::ResultRow r;
  r.item = "scale_factor";
  r.axis = axis;
  r.quantity = q;
  r.value = value;
  r.unit = unit;
  r.U = b.components().empty() ? std::nan("") : b.expanded_uncertainty() * scale;
  r.k = b.components().empty() ? 2.0 : b.coverage_factor();
  r.budget_json = b.components().empty() ? "null" : budget_json(b, scale).dump();
  return r;
}

}  // namespace

std::vector<db::ResultRow> run_scale_factor(ProcedureContext& ctx, const ScaleFactorParams& p) {
  const double sin_lat = std::sin(ctx.station.latitude_rad);
  const double accel_radps2 = core::dps_to_radps(p.accel_dps2);

  double total_s = 0;
  for (double r : p.rates_dps) total_s += 2 * step_seconds(p, r);
  total_s *= static_cast<double>(p.orientations.size());
  double done_s = 0;

  // Points per body axis: orientations sharing an axis (+x and −x) join one fit.
  std::map<int, core::ScaleFactorEstimator> fits;
  int seq = 0;

  for (const auto& orient : p.orientations) {
    const core::AxisUp up = *core::parse_axis_up(orient);
    const int axis = core::vertical_body_axis(up);
    const double s_up = core::vertical_sign(up);
    fits.try_emplace(axis, ctx.station.rate_accuracy);

    ctx.progress(done_s / total_s, "mounting the terminal " + orient + " up");
    ctx.table.stop_all();
    wait_for_rest(ctx, orient, 120);
    ctx.fixture.mount(up);
    ctx.table.prepare(TableAxis::Inner);

    for (double r : p.rates_dps) {
      for (double sign : {+1.0, -1.0}) {
        const double rate_dps = sign * r;
        const double rate_radps = core::dps_to_radps(rate_dps);
        const int turns = turns_for(r, p.min_record_s);
        const double window_s = turns * 360.0 / r;
        const std::string where = orient + " up, " + rate_label(rate_dps);
        const std::string accelerating = orient + " up, accelerating to " + rate_label(rate_dps);
        const std::string recording = "recording " + where;

        ctx.progress(done_s / total_s, where + ": accelerating");
        ctx.table.run_rate(TableAxis::Inner, rate_radps, accel_radps2);

        // At rate, by the table's status, within a device-time budget.
        const GpsTimeNs t_cmd = sample_after(ctx, orient, host_steady_now_ns()).device_time_ns;
        const double reach_budget_s = 2 * std::abs(rate_dps) / p.accel_dps2 + 30;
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
            throw drivers::DeviceError(ctx.table.name(), "inner axis did not reach " + rate_label(rate_dps) + " within " +
                                                             std::to_string(static_cast<int>(reach_budget_s)) + " s" +
                                                             table_silence(ctx));
        }

        // Settle, then record exactly `turns` turns of device time.
        ctx.progress(done_s / total_s, where + ": settling");
        core::ImuSample smp = ctx.next_sample(orient);
        while (smp.device_time_ns < t_at + ns_from_s(p.settle_s)) smp = ctx.next_sample(orient);

        ctx.progress(done_s / total_s, where + ": recording " + std::to_string(turns) + (turns == 1 ? " turn" : " turns"));
        const GpsTimeNs t0 = smp.device_time_ns;
        const GpsTimeNs t1 = t0 + ns_from_s(window_s);
        double sum = 0, sum_sq = 0;
        std::int64_t n = 0;
        GpsTimeNs t_last = t0;
        while (smp.device_time_ns < t1) {
          const drivers::TurntableStatus st = turning_status(ctx, smp, recording);
          const drivers::AxisStatus& ax = st.axis(TableAxis::Inner);
          if (ax.fault) throw_axis_fault(ctx, ax, recording);
          if (!ax.at_rate) throw drivers::DeviceError(ctx.table.name(), "inner axis left the at-rate window while " + recording);
          const double f = smp.gyro_radps[axis];
          sum += f;
          sum_sq += f * f;
          ++n;
          t_last = smp.device_time_ns;
          smp = ctx.next_sample(orient);
          ctx.progress((done_s + step_seconds(p, r) * core::seconds_between(t0, smp.device_time_ns) / window_s) / total_s,
                       where + ": recording " + std::to_string(turns) + (turns == 1 ? " turn" : " turns"));
        }
        if (n < 3) throw drivers::DeviceError(ctx.terminal.name(), "fewer than 3 samples in the " + where + " window");
        const double mean = sum / static_cast<double>(n);
        const double var = std::max(0.0, (sum_sq - static_cast<double>(n) * mean * mean) / static_cast<double>(n - 1));

        db::StepRow step;
        step.job_id = ctx.job_id;
        step.seq = seq++;
        step.item = "scale_factor";
        step.kind = "rate";
        step.orientation = orient;
        step.heading_deg = 0;
        step.rate_dps = rate_dps;
        step.t_start_ns = t0;
        step.t_end_ns = t_last;
        step.params_json = nlohmann::json{{"turns", turns}, {"settle_s", p.settle_s}, {"samples", n},
                                          {"mean_output_dps", core::radps_to_dps(mean)}}.dump();
        ctx.steps.add(step);

        core::ScaleFactorPoint pt;
        pt.input_rate_radps = s_up * (rate_radps + core::kEarthRate_radps * sin_lat);
        pt.mean_output_radps = mean;
        pt.std_of_mean_radps = std::sqrt(var / static_cast<double>(n));
        pt.samples = static_cast<int>(n);
        fits.at(axis).add(pt);
        done_s += step_seconds(p, r);
      }
    }
  }
  ctx.table.stop_all();
  ctx.progress(1.0, "fitting");

  std::vector<db::ResultRow> rows;
  for (auto& [axis, est] : fits) {
    const auto res = est.fit();
    const std::string a = kAxisNames[axis];
    rows.push_back(row(a, "K", res.K, "1", res.K_budget, 1.0));
    rows.push_back(row(a, "K_error_ppm", res.K_error_ppm, "ppm", res.K_budget, 1e6));
    rows.push_back(row(a, "nonlinearity_ppm", res.nonlinearity_ppm, "ppm", res.nonlinearity_budget, 1.0));
    rows.push_back(row(a, "asymmetry_ppm", res.asymmetry_ppm, "ppm", res.asymmetry_budget, 1.0));
  }
  return rows;
}

}  // namespace navcal::server::jobs
