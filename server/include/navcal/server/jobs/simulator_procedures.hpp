#pragma once
// The items measured on the GNSS/INS simulator (SPEC §7.2.5.1, §7.2.6, §7.2.7,
// §7.2.8). Each run: the terminal is switched to the simulator's IMU and to
// navigation output through its control link (§7.2.5.1 c) and its filter is
// restarted; the scenario is loaded to start on a whole second ahead of the
// terminal's clock, the simulated IMU is given the error model of the table
// results (§7.2.5.1 a) and the GNSS the grade asked for; the simulator's truth
// (simulator.truth, 200 Hz), the fixes its receiver hands the terminal
// (simulator.gnss) and the terminal's solutions (terminal.nav) are recorded
// as they arrive, and the run is tagged as a `simulator_run` step
// over its recording window. The results come from the stored streams
// (analysis.hpp). Every exit path leaves the scenario stopped and the RF off
// (JobDevices), and the terminal back on its own IMU and raw output.
#include <optional>
#include <string>

#include "navcal/core/imu_synthesis.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/phases.hpp"

namespace navcal::server::jobs {

/// navcal's default dynamic scenario (S.json text, Appendix C): `duration_s`
/// long from `start_ns`, at the station's position, 10 s at rest, up to
/// `speed_mps` along body X, then turns of ±90° between straight stretches.
std::string default_scenario_json(const Station& station, core::GpsTimeNs start_ns, double duration_s, double speed_mps);

/// The device time of one run of each simulator item [s] (progress, ETA).
double planned_simulator_s(Item item, const JobRequest& req);

/// §7.2.7: `runs` runs, each recorded for record_s after wait_s.
void run_velocity(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress);
/// §7.2.5.1 (and §7.2.6 when the job measures attitude too: the same runs).
void run_position(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress);
/// §7.2.6 on its own (a job without position).
void run_attitude(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress);
/// §7.2.8: aided for aided_s, then every signal cut once the terminal reports
/// an aided solution; recorded until the last hold time after the cut.
void run_outage_hold(ProcedureContext& ctx, const JobRequest& req, const core::ImuErrorModel& imu, const PhaseProgress& progress);

}  // namespace navcal::server::jobs
