#pragma once
// The `analysing` state: a job's results computed from its stored raw record by
// the same core entry points that `navcal analyze` runs, never from values a
// procedure kept aside while it acquired. One estimator and one version per
// result; re-analysing a stored job gives the same results to the last bit.
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/turntable_analysis.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/station.hpp"

namespace navcal::server::jobs {

/// Where the record was taken, as the turntable analysis needs it.
core::Site site_of(const Station& station);
/// The Type B inputs of the station's standards.
core::TurntableAnalysisOptions turntable_options_of(const Station& station);

/// The result rows of the requested turntable items (today scale_factor: K,
/// K_error_ppm, nonlinearity_ppm, asymmetry_ppm per axis the record supports),
/// with estimator version and parameters; job id and record hash are the caller's.
std::vector<db::ResultRow> turntable_results(const core::TurntableAnalysis& a, const JobRequest& req);

/// The bias-stability results of one static record (SI samples as stored): per
/// axis B_s of gyro and accelerometer over the smoothing time (divided by K
/// from `a` when the job measured it, else 1 ± the nominal half-width), and
/// the Allan deviation's angle random walk and bias instability with their
/// 95 % intervals.
std::vector<db::ResultRow> bias_stability_results(std::span<const core::ImuSample> record,
                                                  const core::TurntableAnalysis& a, const BiasStabilityParams& p);

/// The appearance results (one `pass` row per checklist line, 1 or 0) from the
/// answers on the record's `operator` stream.
std::vector<db::ResultRow> appearance_results(std::span<const db::SampleStore::Event> operator_events);

/// The simulator's IMU error model from table results (§7.2.5.1 a): the gyro
/// and accelerometer scale-factor errors, biases and misalignments, and the
/// gyro white noise from the bias stability's angle random walk. Terms without
/// a result are zero.
core::ImuErrorModel simulator_imu_model(std::span<const db::ResultRow> rows);

/// The results of the simulator items from the stored `terminal.nav` and
/// `simulator.truth` streams, by the entry points of `navcal analyze nav` and
/// `navcal analyze outage` (core::compare_run, precision_across_runs,
/// outage_hold): per run and across runs, and the hold errors after the cut.
std::vector<db::ResultRow> simulator_results(const std::shared_ptr<db::Database>& db, std::int64_t job_id,
                                             const JobRequest& req, const Station& station);

/// Every result of job `job_id` from its stored record: the record's turntable
/// rows (record_export.hpp's turntable_rows) through core::analyze_turntable.
/// Throws std::invalid_argument when the record does not support an item
/// asked for (the message says what it lacks).
std::vector<db::ResultRow> analyse_job(const std::shared_ptr<db::Database>& db, std::int64_t job_id,
                                       const JobRequest& req, const Station& station);

}  // namespace navcal::server::jobs
