#include "navcal/server/jobs/record_export.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <string>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::server::jobs {

namespace {

/// Shortest round-trip form of a double.
void put(std::string& line, double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  line.append(buf.data(), r.ptr);
}

}  // namespace

std::int64_t write_turntable_record_csv(const std::shared_ptr<db::Database>& db, std::int64_t job_id, std::ostream& out) {
  out << kTurntableRecordHeader << '\n';
  std::vector<db::StepRow> steps = db::StepRepository(db).for_job(job_id);
  std::sort(steps.begin(), steps.end(), [](const db::StepRow& a, const db::StepRow& b) { return a.seq < b.seq; });
  const db::SampleStore store(db);
  std::int64_t rows = 0;
  bool have_origin = false;
  core::GpsTimeNs origin = 0;
  std::string line;
  for (const auto& s : steps) {
    const std::vector<core::ImuSample> samples = store.read_imu(job_id, "terminal.imu", s.t_start_ns, s.t_end_ns);
    const std::string step_name = s.item + "-" + std::to_string(s.seq);
    for (const auto& x : samples) {
      if (!have_origin) {
        origin = x.device_time_ns;
        have_origin = true;
      }
      line.clear();
      put(line, core::seconds_between(origin, x.device_time_ns));
      line += ',';
      line += step_name;
      line += ',';
      line += s.kind;
      line += ',';
      line += s.orientation;
      line += ',';
      put(line, s.heading_deg);
      line += ',';
      put(line, s.rate_dps);
      for (int i = 0; i < 3; ++i) {
        line += ',';
        put(line, core::radps_to_dps(x.gyro_radps[i]));
      }
      for (int i = 0; i < 3; ++i) {
        line += ',';
        put(line, x.accel_mps2[i]);
      }
      line += '\n';
      out << line;
      ++rows;
    }
  }
  return rows;
}

}  // namespace navcal::server::jobs
