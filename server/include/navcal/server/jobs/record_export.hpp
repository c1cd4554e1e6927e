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
#include <cstdint>
#include <memory>
#include <ostream>

namespace navcal::db { class Database; }

namespace navcal::server::jobs {

inline constexpr const char* kTurntableRecordHeader =
    "time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps,gyro_y_dps,gyro_z_dps,"
    "accel_x_mps2,accel_y_mps2,accel_z_mps2";

/// Writes the record of `job_id`; returns the number of rows. A job without
/// steps writes the header only.
std::int64_t write_turntable_record_csv(const std::shared_ptr<db::Database>& db, std::int64_t job_id, std::ostream& out);

}  // namespace navcal::server::jobs
