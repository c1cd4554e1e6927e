#include "navcal/server/jobs/simulator_procedures.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>
#include <nlohmann/json.hpp>

#include "navcal/core/units.hpp"
#include "navcal/drivers/device_error.hpp"

namespace navcal::server::jobs {
namespace {

using core::GpsTimeNs;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

GpsTimeNs ns_from_s(double s) { return static_cast<GpsTimeNs>(std::llround(s * 1e9)); }

/// Terminal silence (wall clock) the simulator phase tolerates: a liveness
/// check, never a duration; longer than on the table, as the terminal may
/// pause its output while it restarts its filter.
constexpr auto kSilence = std::chrono::seconds(10);

struct SimRun {
  Item item = Item::Velocity;
  int run = 1;
  double wait_s = 0;           ///< recording window opens this long after the start
  double record_s = 0;         ///< and lasts this long
  double output_rate_hz = 10;
  std::optional<double> cut_after_s;  ///< outage: cut every signal this long after the start (the terminal aided then)
  double scenario_s = 0;
};

std::uint64_t seed_of(std::int64_t job, Item item, int run, int stream) {
  return static_cast<std::uint64_t>(job) * 1000 + static_cast<std::uint64_t>(item) * 20 + static_cast<std::uint64_t>(run) * 2 +
         static_cast<std::uint64_t>(stream);
}

bool aided(core::NavSolution s) {
  return s != core::NavSolution::None && s != core::NavSolution::InertialOnly && s != core::NavSolution::Unknown;
}

void simulator_run_phase(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& model, const SimRun& r,
                         const PhaseProgress& progress) {
  if (ctx.skip_done_step()) {
    progress(1.0, "run " + std::to_string(r.run) + " recorded before the interruption");
    return;
  }
  const std::string what = std::string(to_string(r.item)) + " run " + std::to_string(r.run);
  if (ctx.check_environment) ctx.check_environment(what);
  progress(0.0, what + ": reading the terminal's clock");
  auto& control = ctx.devices.control();
  auto& term = ctx.terminal();
  // The terminal's clock, and its pace against the wall clock, from its own
  // IMU's output over a fifth of a second (on the simulator's IMU it outputs
  // nothing until the scenario runs). Hardware runs at 1×, a virtual station
  // at N× real time.
  control.select_imu(drivers::ImuSource::Internal);
  control.set_output(drivers::OutputFormat::Gtimu, ctx.station.terminal_imu_rate_hz);
  term.discard_pending();
  std::optional<core::ImuSample> first, last;
  Clock::time_point first_wall{}, last_wall{};
  const auto asked = Clock::now();
  while (!first || Clock::now() - first_wall < std::chrono::milliseconds(200)) {
    ctx.check_continue();
    const auto s = term.next_imu(std::chrono::milliseconds(50));
    const auto now = Clock::now();
    if (s) {
      if (!first) {
        first = s;
        first_wall = now;
      }
      last = s;
      last_wall = now;
    } else if (!first && now - asked > kSilence) {
      throw drivers::DeviceError(term.name(), "no $GTIMU sample within 10 s of selecting the terminal's own IMU");
    }
  }
  const double wall_s = std::chrono::duration<double>(last_wall - first_wall).count();
  const double pace = wall_s > 0.05 ? std::max(1.0, core::seconds_between(first->device_time_ns, last->device_time_ns) / wall_s) : 1.0;
  // §7.2.5.1 c, d: the terminal navigates with the simulator's IMU and outputs its solution.
  progress(0.0, what + ": switching the terminal to the simulator's IMU");
  control.select_imu(drivers::ImuSource::External);
  control.set_output(drivers::OutputFormat::Gpfpd, r.output_rate_hz);
  control.reset_navigation();  // each run is independent of the last
  // A terminal applies a change at its next output epoch: what it sent until
  // it reports the new settings belongs to none of this run.
  for (const auto asked_switch = Clock::now();;) {
    ctx.check_continue();
    const auto st = control.status();
    if (st.imu == drivers::ImuSource::External && st.format == drivers::OutputFormat::Gpfpd) break;
    if (Clock::now() - asked_switch > kSilence)
      throw drivers::DeviceError(control.name(), "the terminal did not take the simulator's IMU and $GPFPD output within 10 s");
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  term.discard_pending();
  // The scenario starts on a whole second ahead of the terminal's clock by
  // more than the set-up still to come takes (load, configure, arm, run: 3 s
  // of device time, or 0.3 s of wall time at the station's pace, whichever is
  // longer). A start the terminal's clock had passed would have it refuse the
  // scenario's first increments as stale, the rest at the start among them.
  // It follows whatever earlier runs of the job recorded, so the record's
  // time tags only go forward.
  const GpsTimeNs terminal_now =
      last->device_time_ns + ns_from_s(std::chrono::duration<double>(Clock::now() - last_wall).count() * pace);
  GpsTimeNs earliest = terminal_now + ns_from_s(std::max(3.0, 0.3 * pace));
  for (const char* stream : {"terminal.nav", "simulator.truth", "simulator.gnss"})
    earliest = std::max(earliest, ctx.store.latest_time_ns(ctx.job_id, stream) + core::kNsPerSecond);
  const GpsTimeNs start = (earliest / core::kNsPerSecond + 1) * core::kNsPerSecond;

  NavRecorder nav(ctx.store, ctx.job_id, "terminal.nav");
  NavRecorder truth(ctx.store, ctx.job_id, "simulator.truth");
  NavRecorder fixes(ctx.store, ctx.job_id, "simulator.gnss");

  auto& sim = ctx.devices.simulator();
  sim.load(default_scenario_json(ctx.station, start, r.scenario_s, req.simulator.speed_mps), start);
  drivers::SimImuConfig imu;
  imu.rate_hz = 200.0;
  imu.model = model;
  imu.seed = seed_of(ctx.job_id, r.item, r.run, 0);
  sim.configure_imu(imu);
  drivers::SimGnssConfig gnss;
  gnss.grade = req.simulator.grade == "rtk" ? drivers::SimGnssGrade::Rtk : drivers::SimGnssGrade::Dgnss;
  gnss.seed = seed_of(ctx.job_id, r.item, r.run, 1);
  const auto& arm = req.simulator.lever_arm_b_m;
  gnss.lever_arm_b_m = Eigen::Vector3d(arm[0], arm[1], arm[2]);
  sim.configure_gnss(gnss);
  sim.arm();
  sim.run();
  progress(0.0, what + ": scenario running");

  const GpsTimeNs t_end = start + ns_from_s(r.scenario_s);
  const GpsTimeNs t_window = start + ns_from_s(r.wait_s);
  GpsTimeNs last_truth = start, last_nav = start;
  auto nav_wall = Clock::now(), truth_wall = Clock::now();
  // §7.2.8: every GNSS signal is cut at cut_after_s of joint simulation, timed
  // on the simulator's own scenario time (exact at any speed, whatever the
  // lag between it and the terminal's output reaching us); the terminal must
  // have been aided just before it.
  std::optional<GpsTimeNs> cut_ns;
  bool cut_seen = false;
  core::NavSolution solution_before_cut = core::NavSolution::None;
  if (r.cut_after_s) {
    cut_ns = start + ns_from_s(*r.cut_after_s);
    sim.set_signal("ALL", false, *cut_ns);
  }
  for (;;) {
    ctx.check_continue();
    // Bounded per pass: at high virtual speed the simulator refills its queue
    // as fast as it is drained, and the cut below must not wait for it.
    bool any_truth = false;
    for (int k = 0; k < 4000; ++k) {
      auto e = sim.next_truth(std::chrono::milliseconds(0));
      if (!e) break;
      truth.add(*e);
      last_truth = e->t;
      any_truth = true;
    }
    if (any_truth) truth_wall = Clock::now();
    // The receiver's fixes handed to the terminal (10 Hz; none while cut).
    for (int k = 0; k < 4000; ++k) {
      auto g = sim.next_gnss(std::chrono::milliseconds(0));
      if (!g) break;
      fixes.add(*g);
    }
    for (int k = 0; k < 4000; ++k) {
      auto n = term.next_nav(std::chrono::milliseconds(k == 0 && !any_truth ? 20 : 0));
      if (!n) break;
      nav.add(*n);
      last_nav = n->t;
      if (cut_ns && n->t < *cut_ns) solution_before_cut = n->solution;
      nav_wall = Clock::now();
    }
    if (ctx.watch_environment && any_truth) ctx.watch_environment(last_truth, ctx.next_step_seq);
    if (cut_ns && !cut_seen && last_truth >= *cut_ns) {
      cut_seen = true;
      progress(std::clamp(core::seconds_between(start, last_truth) / r.scenario_s, 0.0, 1.0), what + ": GNSS cut");
    }
    const double f = std::clamp(core::seconds_between(start, last_truth) / r.scenario_s, 0.0, 1.0);
    progress(f, what + (last_truth < t_window ? ": waiting for the recording window" : ": recording"));
    if (last_truth >= t_end && last_nav >= t_end - core::kNsPerSecond) break;
    const auto now = Clock::now();
    if (now - truth_wall > kSilence)
      throw drivers::DeviceError(sim.name(), "no truth epoch for 10 s (the last at " +
                                                 json(core::seconds_between(start, last_truth)).dump() + " s into the scenario)");
    if (now - nav_wall > kSilence)
      throw drivers::DeviceError(term.name(), "no navigation solution for 10 s (the last at " +
                                                  json(core::seconds_between(start, last_nav)).dump() + " s into the scenario)");
  }
  if (cut_ns && !aided(solution_before_cut))
    throw drivers::DeviceError(term.name(), "no aided solution before the GNSS cut at " + json(*r.cut_after_s).dump() +
                                                " s of joint simulation (the last one before it: " +
                                                std::string(core::to_string(solution_before_cut)) + "); §7.2.8 cuts an aided terminal");
  sim.stop();
  // Fixes come on the truth's connection in time order: those up to the end are in.
  while (auto g = sim.next_gnss(std::chrono::milliseconds(0))) fixes.add(*g);
  nav.flush();
  truth.flush();
  fixes.flush();
  json params = {{"run", r.run},
                 {"start_ns", start},
                 {"device_s_per_wall_s", pace},
                 {"scenario_s", r.scenario_s},
                 {"output_rate_hz", r.output_rate_hz},
                 {"grade", req.simulator.grade},
                 {"imu_seed", imu.seed},
                 {"gnss_seed", gnss.seed},
                 {"lever_arm_b_m", arm}};
  GpsTimeNs t0 = t_window, t1 = t_window + ns_from_s(r.record_s);
  if (cut_ns) {
    params["cut_ns"] = *cut_ns;
    t0 = std::max(start, *cut_ns - 60 * core::kNsPerSecond);
    t1 = std::min(t_end, *cut_ns + ns_from_s(r.record_s));
  }
  tag_record_step(ctx, r.item, "simulator_run", "", 0.0, 0.0, t0, t1, params.dump());
  progress(1.0, what + " recorded");
}

void runs_of(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, Item item,
             const NavRunParams& p, const PhaseProgress& progress) {
  for (int k = 1; k <= p.runs; ++k) {
    SimRun r;
    r.item = item;
    r.run = k;
    r.wait_s = p.wait_s;
    r.record_s = p.record_s;
    r.output_rate_hz = p.output_rate_hz;
    r.scenario_s = p.wait_s + p.record_s + 2.0;
    simulator_run_phase(ctx, req, imu, r, [&](double f, const std::string& m) {
      progress((k - 1 + std::clamp(f, 0.0, 1.0)) / p.runs, m);
    });
  }
}

}  // namespace

std::string default_scenario_json(const Station& station, core::GpsTimeNs start_ns, double duration_s, double speed_mps) {
  const auto wt = core::week_tow_from_gps_time(start_ns);
  json segments = json::array();
  double left = duration_s;
  const auto add = [&](const char* type, double d, double change) {
    d = std::min(d, left);
    if (d <= 0) return;
    segments.push_back({{"type", type}, {"duration_s", d}, {"change", change}});
    left -= d;
  };
  add("accelerate", 10, 0);           // at rest: the terminal levels
  add("accelerate", 10, speed_mps);   // away along body X: its heading from the GNSS course
  for (int k = 0; left > 0; ++k) {
    add("accelerate", 40, 0);
    if (left >= 30) add("heading", 30, k % 2 ? -90.0 : 90.0);
    else add("accelerate", left, 0);
  }
  return json{{"start", {{"gps_week", wt.week}, {"gps_tow_s", wt.tow_s}}},
              {"initial", {{"lat_deg", core::rad_to_deg(station.latitude_rad)},
                           {"lon_deg", core::rad_to_deg(station.longitude_rad)},
                           {"height_m", station.height_m},
                           {"speed_mps", 0},
                           {"heading_deg", 0}}},
              {"segments", segments}}
      .dump();
}

double planned_simulator_s(Item item, const JobRequest& req) {
  const auto runs = [](const NavRunParams& p) { return p.runs * (p.wait_s + p.record_s + 5.0); };
  switch (item) {
    case Item::Velocity: return runs(req.velocity);
    case Item::Position: return runs(req.position);
    case Item::Attitude: return attitude_shares_position_runs(req) ? 0.0 : runs(req.attitude);
    case Item::OutageHold:
      return req.outage_hold.aided_s + *std::max_element(req.outage_hold.after_s.begin(), req.outage_hold.after_s.end()) + 5.0;
    default: return 0.0;
  }
}

void run_velocity(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress) {
  runs_of(ctx, req, imu, Item::Velocity, req.velocity, progress);
}

void run_position(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress) {
  runs_of(ctx, req, imu, Item::Position, req.position, progress);
}

void run_attitude(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress) {
  if (attitude_shares_position_runs(req)) return;
  runs_of(ctx, req, imu, Item::Attitude, req.attitude, progress);
}

void run_outage_hold(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress) {
  const auto& p = req.outage_hold;
  const double longest = *std::max_element(p.after_s.begin(), p.after_s.end());
  SimRun r;
  r.item = Item::OutageHold;
  r.run = 1;
  r.wait_s = p.aided_s;
  r.record_s = longest + 1.0;
  r.output_rate_hz = p.output_rate_hz;
  r.cut_after_s = p.aided_s;
  r.scenario_s = p.aided_s + longest + 5.0;
  simulator_run_phase(ctx, req, imu, r, progress);
}

}  // namespace navcal::server::jobs
