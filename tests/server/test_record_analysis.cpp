// The exported raw record is exactly what the job measured: a scale-factor job
// on the in-process virtual station, its record exported through
// JobService::record_csv, parsed with the turntable record parser and
// re-analysed with core::analyze_turntable gives the job's own K per axis.
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <thread>

#include "navcal/core/turntable_analysis.hpp"
#include "navcal/core/units.hpp"
#include "navcal/db/database.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/drivers/formats/turntable_record.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/jobs/job_service.hpp"
#include "navcal/server/jobs/station.hpp"
#include "navcal/app/stations.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/jobs/analysis.hpp"
#include "navcal/server/jobs/job_request.hpp"

namespace fs = std::filesystem;
using namespace navcal;
using nlohmann::json;

namespace {

constexpr double kLatitudeDeg = 39.9;

core::GyroErrorModel truth_model() {
  core::GyroErrorModel g;
  g.scale_factor_error = {150e-6, -90e-6, 60e-6};
  g.bias_radps = {core::dph_to_radps(0.5), core::dph_to_radps(-0.3), core::dph_to_radps(0.8)};
  g.misalignment_rad(1, 0) = core::arcsec_to_rad(20);
  g.misalignment_rad(0, 2) = core::arcsec_to_rad(-30);
  g.arw_radpsqrts = core::dpsh_to_radpssqrt(0.05);
  return g;
}

}  // namespace

// Guards the export → parse → re-analysis chain: K per axis from the exported
// record equals the job's stored K to a small fraction of its U (the record
// holds every sample of every step window, values in their shortest exact form).
TEST(RecordAnalysis, ExportedRecordReproducesJobScaleFactor) {
  jobtest::JobBench b(200.0, truth_model());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor"],
      "params": {"scale_factor": {"rates_dps": [10, 50, 200], "min_record_s": 5, "settle_s": 1}}})"), "tester");
  const std::int64_t id = job["id"];
  json done = b.wait_finished(id, std::chrono::seconds(240));
  ASSERT_EQ(done["state"], "done") << done.dump(2);

  std::map<std::string, std::pair<double, double>> job_K;  // axis → (K, U)
  const json results = b.service->results(id)["results"];
  for (const auto& r : results)
    if (r["quantity"] == "K") job_K[r["axis"].get<std::string>()] = {r["value"].get<double>(), r["U"].get<double>()};
  ASSERT_EQ(job_K.size(), 3u) << results.dump(2);

  const std::string csv = b.service->record_csv(id);
  const std::vector<core::TurntableRow> rows = drivers::formats::parse_turntable_record(csv, "record.csv");
  ASSERT_GT(rows.size(), 3u * 6u * 100u);
  for (const auto& r : rows) ASSERT_EQ(r.test, core::TurntableTest::Rate);

  const core::TurntableAnalysis a =
      core::analyze_turntable(rows, core::Site{core::deg_to_rad(kLatitudeDeg), 0.0, std::nullopt});
  const char* axes[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(a.gyro_scale_factor[i].has_value()) << axes[i];
    const auto [K, U] = job_K.at(axes[i]);
    ASSERT_GT(U, 0.0);
    EXPECT_NEAR(a.gyro_scale_factor[i]->K, K, 0.01 * U) << "axis " << axes[i];
    // Both agree with the virtual terminal's truth within U as well.
    EXPECT_NEAR(a.gyro_scale_factor[i]->K - 1.0, truth_model().scale_factor_error[i], a.gyro_scale_factor[i]->K_budget.expanded_uncertainty());
  }
  // Rate steps only: no bias, no accelerometer result, and the notes say why.
  EXPECT_FALSE(a.gyro_bias.has_value());
  EXPECT_FALSE(a.accel_six_position.has_value());
}

// One estimator: the job's results come from its stored record, and re-analysing
// the stored job — in the engine, or `navcal analyze imu`'s path on the exported
// CSV — gives them again to the last bit (values, U, k and budgets).
TEST(RecordAnalysis, ReanalysingAStoredJobReproducesItsResultsExactly) {
  jobtest::JobBench b(200.0, truth_model());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor"],
      "params": {"scale_factor": {"rates_dps": [10, 50, 200], "orientations": ["+z", "-z"], "min_record_s": 5, "settle_s": 1}}})"),
                               "tester");
  const std::int64_t id = job["id"];
  ASSERT_EQ(b.wait_finished(id, std::chrono::seconds(240))["state"], "done");
  const std::vector<db::ResultRow> stored = db::ResultRepository(b.db).for_job(id);
  ASSERT_EQ(stored.size(), 4u) << "K, K_error_ppm, nonlinearity, asymmetry of z (both ±z mountings in one fit)";
  for (const auto& r : stored) {
    EXPECT_EQ(r.estimator_version, core::TurntableAnalysis::kVersion);
    EXPECT_EQ(r.record_hash, db::SampleStore(b.db).record_hash(id));
  }

  const auto row = db::JobRepository(b.db).get(id);
  const server::jobs::JobRequest req = server::jobs::stored_job_request(row->request_json, {});
  const auto station = app::virtual_station_entry(*b.vs);
  const auto again = server::jobs::analyse_job(b.db, id, req, *station);

  const std::string csv = b.service->record_csv(id);
  const auto offline = server::jobs::turntable_results(
      core::analyze_turntable(drivers::formats::parse_turntable_record(csv, "record.csv"), server::jobs::site_of(*station),
                              server::jobs::turntable_options_of(*station)),
      req);
  for (const auto* other : {&again, &offline}) {
    ASSERT_EQ(other->size(), stored.size());
    for (std::size_t i = 0; i < stored.size(); ++i) {
      const auto& s = stored[i];
      const auto& o = (*other)[i];
      EXPECT_EQ(o.item, s.item);
      EXPECT_EQ(o.axis, s.axis);
      EXPECT_EQ(o.quantity, s.quantity);
      EXPECT_EQ(o.value, s.value) << s.quantity << ": bit-identical";
      if (std::isnan(s.U)) EXPECT_TRUE(std::isnan(o.U));
      else EXPECT_EQ(o.U, s.U) << s.quantity;
      EXPECT_EQ(o.k, s.k) << s.quantity;
      EXPECT_EQ(o.budget_json, s.budget_json) << s.quantity;
      EXPECT_EQ(o.params_json, s.params_json);
    }
  }
}
