#pragma once
// The procedures of the items measured on the rate table. Each only drives the
// table and the fixture and records (steps tagged on the job's record); the
// results come from the stored record (analysis.hpp).
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/phases.hpp"
#include "navcal/server/jobs/procedure.hpp"

namespace navcal::server::jobs {

/// The device time an item's acquisition is planned to take [s] (progress, ETA).
double planned_device_s(Item item, const JobRequest& req);

/// Whether the scale-factor steps of `req` (rate steps at ≥ 2 rates with every
/// axis up) also give the misalignment, so that item records nothing of its own.
bool misalignment_shares_scale_factor_steps(const JobRequest& req);

/// SPEC §7.2.2: ± each rate for whole turns, each orientation up in turn.
void run_scale_factor(ProcedureContext& ctx, const ScaleFactorParams& p, const PhaseProgress& progress);
/// SPEC §7.2.4 on its own: ± each rate with X, Y and Z up.
void run_misalignment(ProcedureContext& ctx, const MisalignmentParams& p, const PhaseProgress& progress);
/// SPEC §7.2.3: four headings 90° apart, a static dwell at each.
void run_bias(ProcedureContext& ctx, const BiasParams& p, const PhaseProgress& progress);
/// One static record at a heading (bias stability, Allan deviation).
void run_bias_stability(ProcedureContext& ctx, const BiasStabilityParams& p, const PhaseProgress& progress);
/// Six positions (±X, ±Y, ±Z up) at one heading, a static dwell at each.
void run_accel(ProcedureContext& ctx, const AccelParams& p, const PhaseProgress& progress);

}  // namespace navcal::server::jobs
