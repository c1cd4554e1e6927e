#pragma once
// The raw turntable record of a job in the layout `navcal analyze imu` reads:
//
//   time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps,gyro_y_dps,gyro_z_dps,
//   accel_x_mps2,accel_y_mps2,accel_z_mps2
//
// one row per recorded terminal sample inside a procedure step's recording
// window (samples taken while the table accelerates or settles belong to no step
// and are not exported; they stay in the database). time_s is the device time
// tag in seconds since the first exported sample; step is "<item>-<seq>"; test
// is the step's kind (rate, four_position, six_position, static); orientation is
// the body axis pointing up ("+x" … "-z"); heading_deg the table azimuth; rate_dps
// the table rate about the vertical (right-handed about up). Numbers are written
// in their shortest exact form, so a re-analysis sees the very values recorded.
#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "navcal/core/time.hpp"
#include "navcal/core/turntable_analysis.hpp"

namespace navcal::db { class Database; }

namespace navcal::server::jobs {

inline constexpr const char* kTurntableRecordHeader =
    "time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps,gyro_y_dps,gyro_z_dps,"
    "accel_x_mps2,accel_y_mps2,accel_z_mps2";

/// One row of the record in the record's own (edge) units, as the CSV holds it.
struct TurntableRecordLine {
  double time_s = 0;
  std::string step;         ///< "<item>-<seq>"
  std::string test;         ///< the step's kind
  std::string orientation;  ///< "+x" … "-z"
  double heading_deg = 0;
  double rate_dps = 0;
  std::array<double, 3> gyro_dps{};
  std::array<double, 3> accel_mps2{};
};

/// Device-time window of an export, inclusive (the whole record by default).
struct RecordWindow {
  core::GpsTimeNs from_ns = std::numeric_limits<core::GpsTimeNs>::min();
  core::GpsTimeNs to_ns = std::numeric_limits<core::GpsTimeNs>::max();
};

/// Every row of the record of `job_id` within `window`, in step order; returns how many.
std::int64_t for_each_turntable_record_line(const std::shared_ptr<db::Database>& db, std::int64_t job_id,
                                            const std::function<void(const TurntableRecordLine&)>& each,
                                            RecordWindow window = {});

/// The record of `job_id` as core::analyze_turntable takes it: the rows of the
/// CSV converted exactly as formats::parse_turntable_record converts them, so
/// the job's own analysis and `navcal analyze imu` on the exported CSV see the
/// very same numbers and give the same results to the last bit. Throws
/// std::invalid_argument for a step whose kind or orientation is unknown.
std::vector<core::TurntableRow> turntable_rows(const std::shared_ptr<db::Database>& db, std::int64_t job_id);

/// Writes the record of `job_id`; returns the number of rows. A job without
/// steps writes the header only.
std::int64_t write_turntable_record_csv(const std::shared_ptr<db::Database>& db, std::int64_t job_id, std::ostream& out,
                                        RecordWindow window = {});

}  // namespace navcal::server::jobs
