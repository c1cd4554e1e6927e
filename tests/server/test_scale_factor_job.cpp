// The scale-factor job end to end in one process: the virtual station's
// devices on loopback (real Modbus TCP, real terminal TCP stream), a SQLite
// file, the job service's runner and the estimators.
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <chrono>
#include <filesystem>
#include <map>
#include <sstream>
#include <thread>

#include "navcal/core/orientation.hpp"
#include "navcal/core/units.hpp"
#include "navcal/db/database.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/server/jobs/refusal.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/jobs/job_service.hpp"
#include "navcal/server/jobs/record_export.hpp"
#include "navcal/server/jobs/station.hpp"
#include "navcal/app/stations.hpp"

namespace fs = std::filesystem;
using namespace navcal;
using nlohmann::json;

namespace {

core::GyroErrorModel truth_model() {
  core::GyroErrorModel g;
  g.scale_factor_error = {150e-6, -90e-6, 60e-6};
  g.bias_radps = {core::dph_to_radps(0.5), core::dph_to_radps(-0.3), core::dph_to_radps(0.8)};
  g.misalignment_rad(1, 0) = core::arcsec_to_rad(20);
  g.misalignment_rad(2, 0) = core::arcsec_to_rad(-15);
  g.misalignment_rad(0, 1) = core::arcsec_to_rad(10);
  g.misalignment_rad(2, 1) = core::arcsec_to_rad(25);
  g.misalignment_rad(0, 2) = core::arcsec_to_rad(-30);
  g.misalignment_rad(1, 2) = core::arcsec_to_rad(12);
  g.arw_radpsqrts = core::dpsh_to_radpssqrt(0.05);
  return g;
}

}  // namespace

// Guards the whole chain: the fitted K error of each axis agrees with the virtual
// terminal's configured truth within the stated expanded uncertainty, every raw
// sample is in the record, and each result carries version, params and hash.
TEST(ScaleFactorJob, AgreesWithVirtualTruthWithinU) {
  jobtest::JobBench b(200.0, truth_model());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor"],
      "params": {"scale_factor": {"rates_dps": [10, 50, 200], "min_record_s": 5, "settle_s": 1}}})"), "tester");
  const std::int64_t id = job["id"];
  // The runner may have picked the job up before create() read it back.
  EXPECT_TRUE(job["state"] == "queued" || job["state"] == "running") << job.dump(2);
  json done = b.wait_finished(id, std::chrono::seconds(240));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_DOUBLE_EQ(done["progress"].get<double>(), 1.0);

  json res = b.service->results(id)["results"];
  ASSERT_EQ(res.size(), 12u) << res.dump(2);
  const double truth_ppm[3] = {150, -90, 60};
  db::SampleStore store(b.db);
  const auto hash = store.record_hash(id);
  for (const auto& r : res) {
    EXPECT_EQ(r["record_hash"], hash);
    EXPECT_EQ(r["estimator_version"], "turntable_analysis/1") << "the results come from the record, as analyze imu computes them";
    if (r["quantity"] != "K_error_ppm") continue;
    const int axis = r["axis"] == "x" ? 0 : r["axis"] == "y" ? 1 : 2;
    const double v = r["value"], U = r["U"];
    EXPECT_GT(U, 0.0);
    EXPECT_LT(U, 200.0) << "U should be dominated by the table's 5e-5 rate accuracy, not blow up";
    EXPECT_NEAR(v, truth_ppm[axis], U) << "axis " << r["axis"];
    EXPECT_EQ(r["unit"], "ppm");
    EXPECT_EQ(r["k"].get<double>() > 1.9, true);
  }
  // 6 rate steps × 3 orientations of recording, plus acceleration and settling: all recorded.
  EXPECT_GT(store.count_imu(id, "terminal.imu"), 3 * 6 * 500);
  db::StepRepository steps(b.db);
  auto rows = steps.for_job(id);
  ASSERT_EQ(rows.size(), 18u);
  for (const auto& s : rows) {
    EXPECT_EQ(s.kind, "rate");
    // The window is a whole number of turns by device time (to one 10 ms sample).
    const double turns = std::abs(s.rate_dps) * core::seconds_between(s.t_start_ns, s.t_end_ns) / 360.0;
    EXPECT_NEAR(turns, std::round(turns), std::abs(s.rate_dps) * 0.011 / 360.0 + 1e-9) << s.rate_dps;
  }

  // The raw record exports to the `navcal analyze imu` layout: every sample of
  // every step window, with the step's table state, values as recorded.
  const std::string csv = b.service->record_csv(id);
  std::istringstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line, server::jobs::kTurntableRecordHeader);
  std::map<std::string, std::vector<std::vector<std::string>>> by_step;
  double prev_t = -1;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) f.push_back(c);
    ASSERT_EQ(f.size(), 12u) << line;
    EXPECT_GT(std::stod(f[0]), prev_t) << "time_s increases";
    prev_t = std::stod(f[0]);
    by_step[f[1]].push_back(f);
  }
  ASSERT_EQ(by_step.size(), rows.size());
  for (const auto& s : rows) {
    const auto& r = by_step["scale_factor-" + std::to_string(s.seq)];
    ASSERT_EQ(static_cast<std::int64_t>(r.size()),
              static_cast<std::int64_t>(store.read_imu(id, "terminal.imu", s.t_start_ns, s.t_end_ns).size()));
    ASSERT_FALSE(r.empty());
    EXPECT_EQ(r[0][2], "rate");
    EXPECT_EQ(r[0][3], s.orientation);
    EXPECT_DOUBLE_EQ(std::stod(r[0][5]), s.rate_dps);
    // The sensitive axis's mean output over the whole turns ≈ K·(rate + earth-rate component).
    const int col = 6 + core::vertical_body_axis(*core::parse_axis_up(s.orientation));
    double sum = 0;
    for (const auto& f : r) sum += std::stod(f[col]);
    const double mean_dps = sum / static_cast<double>(r.size());
    EXPECT_NEAR(mean_dps / s.rate_dps, 1.0, 1e-3) << s.orientation << " " << s.rate_dps;
  }
}

// Guards the failure path: a dropped turntable link fails the job with a message
// naming the turntable, the table comes to rest, and recorded samples are kept.
TEST(ScaleFactorJob, DroppedTurntableLinkFailsSafely) {
  jobtest::JobBench b(50.0, truth_model());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor"],
      "params": {"scale_factor": {"rates_dps": [20, 100], "min_record_s": 30}}})"), "tester");
  const std::int64_t id = job["id"];
  // Wait until the table turns, then cut it off: stalled replies and dropped sockets.
  b.wait_inner_rate([](double w) { return std::abs(w) >= core::dps_to_radps(10); }, std::chrono::seconds(60));
  ASSERT_GT(std::abs(b.vs->turntable().axis_truth(0).rate_radps), core::dps_to_radps(10));
  b.vs->turntable().inject(drivers::emulators::TableFault::StallReplies);
  b.vs->turntable().inject(drivers::emulators::TableFault::DropConnections);

  json done = b.wait_finished(id, std::chrono::seconds(60));
  EXPECT_EQ(done["state"], "failed");
  const std::string msg = done["message"];
  EXPECT_NE(msg.find("turntable"), std::string::npos) << msg;
  EXPECT_NE(msg.find("samples"), std::string::npos) << msg;
  EXPECT_NE(msg.find("kept in the record"), std::string::npos) << msg;
  // The table's own safety (dropped connection while moving / watchdog) brings it to rest.
  b.wait_inner_rate([](double w) { return std::abs(w) <= 1e-9; }, std::chrono::seconds(10));
  EXPECT_NEAR(b.vs->turntable().axis_truth(0).rate_radps, 0.0, 1e-9);
  db::SampleStore store(b.db);
  EXPECT_GT(store.count_imu(id, "terminal.imu"), 100);
  EXPECT_TRUE(b.service->results(id)["results"].empty());
}

// Guards the Modbus-timeout path: replies stall on an open connection, the driver
// declares the link lost after three failed polls, the job fails naming the
// turntable and the timeout, the table's watchdog brings it to rest, and every
// sample the message says was kept is in the database.
TEST(ScaleFactorJob, StalledTurntableRepliesFailTheJobSafely) {
  jobtest::JobBench b(50.0, truth_model());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor"],
      "params": {"scale_factor": {"rates_dps": [20, 100], "min_record_s": 30}}})"), "tester");
  const std::int64_t id = job["id"];
  b.wait_inner_rate([](double w) { return std::abs(w) >= core::dps_to_radps(10); }, std::chrono::seconds(60));
  ASSERT_GT(std::abs(b.vs->turntable().axis_truth(0).rate_radps), core::dps_to_radps(10));
  b.vs->turntable().inject(drivers::emulators::TableFault::StallReplies);

  json done = b.wait_finished(id, std::chrono::seconds(60));
  ASSERT_EQ(done["state"], "failed") << done.dump(2);
  const std::string msg = done["message"];
  EXPECT_NE(msg.find("turntable"), std::string::npos) << msg;
  // Either the driver's verdict (three polls timed out) or the procedure's (the
  // status stopped while the terminal streamed), whichever comes first.
  EXPECT_TRUE(msg.find("timed out") != std::string::npos || msg.find("time out") != std::string::npos) << msg;
  b.wait_inner_rate([](double w) { return std::abs(w) <= 1e-9; }, std::chrono::seconds(10));
  EXPECT_NEAR(b.vs->turntable().axis_truth(0).rate_radps, 0.0, 1e-9);

  const auto open = msg.rfind('(');
  ASSERT_NE(open, std::string::npos) << msg;
  const long kept = std::stol(msg.substr(open + 1));
  db::SampleStore store(b.db);
  EXPECT_GT(kept, 100) << msg;
  EXPECT_EQ(store.count_imu(id, "terminal.imu"), kept) << msg;
}

// Guards the service's refusals (the routes map them to problem+json).
TEST(ScaleFactorJob, UnknownStationIs404) {
  jobtest::JobBench b(10.0, {});
  try {
    b.service->create(json{{"station", "bench-9"}, {"items", {"scale_factor"}}}, "tester");
    FAIL();
  } catch (const server::jobs::Refusal& e) {
    EXPECT_EQ(e.kind(), server::jobs::RefusalKind::NotFound);
    EXPECT_EQ(e.field(), "/station");
  }
  EXPECT_THROW(b.service->get(12345), server::jobs::Refusal);
  json st = b.service->station("virtual-1");
  EXPECT_EQ(st["state"], "idle");
}
