#pragma once
// The phases table procedures are built from. Each moves only the table and the
// fixture it is given, judges every duration by the terminal's own time tags
// (so a procedure runs the same at 1× on hardware as at 200× on the virtual
// station), checks the table's status against each sample, and tags what it
// records as a step on the job's record (item, kind, orientation, heading,
// rate, time span). The caller holds the TableSafeGuard: every exit path leaves
// the table stopped. Every failure is a DeviceError naming the device and the fault.
#include <functional>
#include <string>

#include "navcal/core/turntable_analysis.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/procedure.hpp"

namespace navcal::server::jobs {

/// Progress within one phase: its own fraction 0…1 and what it is doing.
using PhaseProgress = std::function<void(double fraction, const std::string& message)>;

/// Tags an interval of the job's record as its next step (seq in plan order).
void tag_record_step(ProcedureContext& ctx, Item item, const std::string& kind, const std::string& orientation,
                     double heading_deg, double rate_dps, core::GpsTimeNs t0, core::GpsTimeNs t1,
                     const std::string& params_json);

/// The server's clock as a GPS time tag (UTC + 18 leap seconds): the time tag
/// of what a person does (prompts and answers), which no device time-tags.
core::GpsTimeNs gps_time_now_ns();

/// Puts a prompt to the operator and waits for the answer, tagged as a
/// `prompt` step from asking to answering. After a resume, a prompt answered
/// before the interruption is skipped (its answer is on the record already).
PromptAnswer prompt_phase(ProcedureContext& ctx, Item item, const Prompt& prompt);

/// Stops the table, waits (by device time) until the inner axis is at rest,
/// mounts the terminal with body axis `orientation` ("+x" … "-z") up, and
/// prepares the inner axis. On a real station the fixture prompts the operator.
void mount_phase(ProcedureContext& ctx, const std::string& orientation);

/// A steady rate about the vertical for a whole number of turns.
struct RateStep {
  Item item = Item::ScaleFactor;
  std::string orientation;  ///< body axis up
  double rate_dps = 0;      ///< signed, right-handed about up
  int turns = 1;            ///< recorded whole turns
  double settle_s = 2;      ///< after at-rate, before recording
  double accel_dps2 = 50;
};
/// Accelerates to the rate, waits for at-rate (by the table's status, then by
/// the terminal's own output, which must show the rate steadily with the
/// orientation up) and the settling time, records exactly `turns` turns and
/// tags them as a `rate` step.
void rate_step_phase(ProcedureContext& ctx, const RateStep& step, const PhaseProgress& progress);

/// A static dwell at a table heading.
struct Dwell {
  Item item = Item::Bias;
  core::TurntableTest kind = core::TurntableTest::FourPosition;
  std::string orientation;    ///< body axis up
  double heading_deg = 0;     ///< table azimuth, clockwise seen from above
  double settle_s = 10;       ///< after in-position, before recording
  double dwell_s = 300;       ///< recorded
  double move_rate_dps = 30;  ///< positioning rate
  double accel_dps2 = 50;
};
/// Turns the table to the heading (the nearest equivalent angle), waits for
/// in-position (by the table's status, then by the terminal's own output, which
/// must show it at rest with the orientation up) and the settling time, records
/// `dwell_s` at rest and tags it as a step of `kind` (four_position,
/// six_position or static).
void dwell_phase(ProcedureContext& ctx, const Dwell& dwell, const PhaseProgress& progress);

}  // namespace navcal::server::jobs
