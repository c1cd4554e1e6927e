#include "navcal/server/jobs/record_export.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/orientation.hpp"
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

std::int64_t for_each_turntable_record_line(const std::shared_ptr<db::Database>& db, std::int64_t job_id,
                                            const std::function<void(const TurntableRecordLine&)>& each,
                                            RecordWindow window) {
  std::vector<db::StepRow> steps = db::StepRepository(db).for_job(job_id);
  std::sort(steps.begin(), steps.end(), [](const db::StepRow& a, const db::StepRow& b) { return a.seq < b.seq; });
  const db::SampleStore store(db);
  std::int64_t rows = 0;
  bool have_origin = false;
  core::GpsTimeNs origin = 0;
  TurntableRecordLine line;
  for (const auto& s : steps) {
    if (!core::parse_turntable_test(s.kind)) continue;  // a prompt or a simulator run: not a table step
    const core::GpsTimeNs t0 = std::max(s.t_start_ns, window.from_ns), t1 = std::min(s.t_end_ns, window.to_ns);
    if (t1 < t0) continue;
    const std::vector<core::ImuSample> samples = store.read_imu(job_id, "terminal.imu", t0, t1);
    line.step = s.item + "-" + std::to_string(s.seq);
    line.test = s.kind;
    line.orientation = s.orientation;
    line.heading_deg = s.heading_deg;
    line.rate_dps = s.rate_dps;
    for (const auto& x : samples) {
      if (!have_origin) {
        origin = x.device_time_ns;
        have_origin = true;
      }
      line.time_s = core::seconds_between(origin, x.device_time_ns);
      for (int i = 0; i < 3; ++i) {
        line.gyro_dps[static_cast<std::size_t>(i)] = core::radps_to_dps(x.gyro_radps[i]);
        line.accel_mps2[static_cast<std::size_t>(i)] = x.accel_mps2[i];
      }
      each(line);
      ++rows;
    }
  }
  return rows;
}

std::vector<core::TurntableRow> turntable_rows(const std::shared_ptr<db::Database>& db, std::int64_t job_id) {
  std::vector<core::TurntableRow> rows;
  std::string last_test, last_orientation;
  core::TurntableTest test{};
  core::AxisUp orientation{};
  for_each_turntable_record_line(db, job_id, [&](const TurntableRecordLine& l) {
    if (rows.empty() || l.test != last_test) {
      const auto t = core::parse_turntable_test(l.test);
      if (!t) throw std::invalid_argument("step " + l.step + ": unknown kind '" + l.test + "'");
      test = *t;
      last_test = l.test;
    }
    if (rows.empty() || l.orientation != last_orientation) {
      const auto o = core::parse_axis_up(l.orientation);
      if (!o) throw std::invalid_argument("step " + l.step + ": unknown orientation '" + l.orientation + "'");
      orientation = *o;
      last_orientation = l.orientation;
    }
    // The conversions of formats::parse_turntable_record, applied to the values it
    // would read back (the CSV writes each in its shortest exact form).
    core::TurntableRow r;
    r.time_s = l.time_s;
    r.step = l.step;
    r.test = test;
    r.orientation = orientation;
    r.heading_rad = core::deg_to_rad(l.heading_deg);
    r.rate_radps = core::dps_to_radps(l.rate_dps);
    r.gyro_radps = {core::dps_to_radps(l.gyro_dps[0]), core::dps_to_radps(l.gyro_dps[1]), core::dps_to_radps(l.gyro_dps[2])};
    r.accel_mps2 = {l.accel_mps2[0], l.accel_mps2[1], l.accel_mps2[2]};
    rows.push_back(std::move(r));
  });
  return rows;
}

std::int64_t write_turntable_record_csv(const std::shared_ptr<db::Database>& db, std::int64_t job_id, std::ostream& out,
                                        RecordWindow window) {
  out << kTurntableRecordHeader << '\n';
  std::string text;
  return for_each_turntable_record_line(db, job_id, [&](const TurntableRecordLine& l) {
    text.clear();
    put(text, l.time_s);
    text += ',';
    text += l.step;
    text += ',';
    text += l.test;
    text += ',';
    text += l.orientation;
    text += ',';
    put(text, l.heading_deg);
    text += ',';
    put(text, l.rate_dps);
    for (double v : l.gyro_dps) {
      text += ',';
      put(text, v);
    }
    for (double v : l.accel_mps2) {
      text += ',';
      put(text, v);
    }
    text += '\n';
    out << text;
  }, window);
}

}  // namespace navcal::server::jobs
