// The table items other than the scale factor, as jobs on the in-process virtual
// station: four-position bias, misalignment (on its own and from the scale
// factor's steps), six-position accelerometers. Each agrees with the virtual
// terminal's configured error model within its U, the record holds the tagged
// steps, and deviations from the specification are stated on the job.
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <span>
#include <string>
#include <thread>

#include "navcal/app/stations.hpp"
#include "navcal/core/units.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/jobs/refusal.hpp"

using namespace navcal;
using nlohmann::json;

namespace {

using jobtest::gyro_truth;

core::AccelErrorModel accel_truth() {
  core::AccelErrorModel a;
  a.scale_factor_error = {300e-6, -200e-6, 150e-6};
  a.bias_mps2 = {8e-3, -5e-3, 12e-3};
  a.misalignment_rad(1, 0) = core::arcsec_to_rad(40);
  a.misalignment_rad(0, 2) = core::arcsec_to_rad(-60);
  a.vrw_mpspsqrts = 0.0002;
  return a;
}

const std::map<std::string, std::pair<int, int>> kPairs = {{"yx", {1, 0}}, {"zx", {2, 0}}, {"xy", {0, 1}},
                                                           {"zy", {2, 1}}, {"xz", {0, 2}}, {"yz", {1, 2}}};
int axis_index(const std::string& a) { return a == "x" ? 0 : a == "y" ? 1 : 2; }

}  // namespace

TEST(TableItems, BiasMisalignmentAndAccelerometersAgreeWithTheTruth) {
  jobtest::JobBench b(200.0, gyro_truth(), 39.9, accel_truth());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias", "misalignment", "accel"],
      "params": {"bias": {"dwell_s": 60, "settle_s": 2},
                 "misalignment": {"rates_dps": [20, 100], "min_record_s": 5, "settle_s": 1},
                 "accel": {"dwell_s": 30, "settle_s": 2}}})"),
                               "tester");
  const std::int64_t id = job["id"];
  ASSERT_EQ(job["deviations"].size(), 2u) << "the shortened dwells are stated: " << job.dump(2);
  const json done = b.wait_finished(id, std::chrono::seconds(300));
  ASSERT_EQ(done["state"], "done") << done.dump(2);

  std::map<std::string, int> counts;
  for (const json results = b.service->results(id)["results"]; const auto& r : results) {
    const std::string item = r["item"], axis = r["axis"], q = r["quantity"];
    ++counts[item];
    const double v = r["value"], U = r["U"];
    ASSERT_GT(U, 0.0) << r.dump();
    EXPECT_EQ(r["estimator_version"], "turntable_analysis/1");
    double truth = 0;
    if (item == "bias") {
      truth = core::radps_to_dph(gyro_truth().bias_radps[axis_index(axis)]);
      EXPECT_EQ(q, "bias_dph");
    } else if (item == "misalignment") {
      const auto [i, j] = kPairs.at(axis);
      truth = core::rad_to_arcsec(gyro_truth().misalignment_rad(i, j));
    } else if (item == "accel" && q == "bias_mps2") {
      truth = accel_truth().bias_mps2[axis_index(axis)];
    } else if (item == "accel" && q == "K_error_ppm") {
      truth = accel_truth().scale_factor_error[axis_index(axis)] * 1e6;
    } else if (item == "accel" && q == "misalignment_arcsec") {
      const auto [i, j] = kPairs.at(axis);
      truth = core::rad_to_arcsec(accel_truth().misalignment_rad(i, j));
    } else {
      ADD_FAILURE() << "unexpected result " << r.dump();
    }
    // U is a 95 % interval: with 21 results a correct estimator would leave one
    // of them outside U in most runs. 1.5 U is about 3σ.
    EXPECT_NEAR(v, truth, 1.5 * U) << r.dump();
  }
  EXPECT_EQ(counts["bias"], 3);
  EXPECT_EQ(counts["misalignment"], 6);
  EXPECT_EQ(counts["accel"], 12);

  // The record's steps: 4 four-position dwells, 3 axes × 2 rates × ± rate steps, 6 six-position dwells.
  std::map<std::string, int> kinds;
  for (const auto& s : db::StepRepository(b.db).for_job(id)) ++kinds[s.kind];
  EXPECT_EQ(kinds["four_position"], 4);
  EXPECT_EQ(kinds["rate"], 12);
  EXPECT_EQ(kinds["six_position"], 6);
}

// With the scale factor measured over all three axes in the same job, the
// misalignment comes from its rate steps: no step of its own is recorded.
TEST(TableItems, MisalignmentSharesTheScaleFactorSteps) {
  jobtest::JobBench b(200.0, gyro_truth());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor", "misalignment"],
      "params": {"scale_factor": {"rates_dps": [10, 50, 200], "min_record_s": 5, "settle_s": 1}}})"),
                               "tester");
  const std::int64_t id = job["id"];
  EXPECT_TRUE(job["deviations"].empty()) << job.dump(2);
  ASSERT_EQ(b.wait_finished(id, std::chrono::seconds(300))["state"], "done");
  int misalignment_rows = 0;
  for (const json results = b.service->results(id)["results"]; const auto& r : results)
    if (r["item"] == "misalignment") {
      ++misalignment_rows;
      const auto [i, j] = kPairs.at(r["axis"].get<std::string>());
      EXPECT_NEAR(r["value"].get<double>(), core::rad_to_arcsec(gyro_truth().misalignment_rad(i, j)),
                  1.5 * r["U"].get<double>())
          << r.dump();
    }
  EXPECT_EQ(misalignment_rows, 6);
  for (const auto& s : db::StepRepository(b.db).for_job(id)) EXPECT_EQ(s.item, "scale_factor");
}

// The record of a job as the API lists it: steps as tagged intervals, streams
// with count and SHA-256, and the terminal.imu CSV cut to a device-time window.
TEST(JobRecord, StepsStreamsAndAWindowOfTheCsv) {
  jobtest::JobBench b(200.0, gyro_truth());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias"],
      "params": {"bias": {"dwell_s": 20, "settle_s": 1}}})"),
                               "tester");
  const std::int64_t id = job["id"];
  ASSERT_EQ(b.wait_finished(id, std::chrono::seconds(120))["state"], "done");

  const json steps = b.service->steps(id)["steps"];
  ASSERT_EQ(steps.size(), 4u) << steps.dump(2);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    EXPECT_EQ(steps[i]["seq"], i);
    EXPECT_EQ(steps[i]["item"], "bias");
    EXPECT_EQ(steps[i]["kind"], "four_position");
    EXPECT_EQ(steps[i]["run"], i + 1);
    EXPECT_EQ(steps[i]["heading_deg"], 90.0 * static_cast<double>(i));
    EXPECT_EQ(steps[i]["state"], "done");
    const double span_s = (steps[i]["t_end_ns"].get<std::int64_t>() - steps[i]["t_start_ns"].get<std::int64_t>()) * 1e-9;
    EXPECT_NEAR(span_s, 20.0, 0.05) << "the dwell is timed by the terminal's own time tags";
  }

  const json streams = b.service->streams(id);
  ASSERT_EQ(streams["streams"].size(), 2u) << streams.dump();
  EXPECT_EQ(streams["streams"][0]["name"], "environment") << "read from the station's transmitter before the item";
  EXPECT_EQ(streams["streams"][0]["count"], 1);
  EXPECT_EQ(streams["streams"][1]["name"], "terminal.imu");
  EXPECT_EQ(streams["streams"][1]["count"], db::SampleStore(b.db).count_imu(id, "terminal.imu"));
  EXPECT_NE(streams["streams"][1]["sha256"], streams["record_sha256"]) << "the record's hash covers both streams";
  EXPECT_EQ(streams["record_sha256"], db::SampleStore(b.db).record_hash(id));
  // Asked again, the digest comes from the cache, and is the same; once the
  // record grows (a block appended, as a resumed job appends), it is taken anew.
  EXPECT_EQ(b.service->streams(id), streams);
  {
    db::SampleStore store(b.db);
    const db::SampleStore::Event note{steps.back()["t_end_ns"].get<std::int64_t>() + 1, R"({"note":"appended"})"};
    store.append_events(id, "operator", std::span<const db::SampleStore::Event>(&note, 1));
  }
  const json grown = b.service->streams(id);
  ASSERT_EQ(grown["streams"].size(), 3u) << grown.dump();
  EXPECT_EQ(grown["streams"][1]["name"], "operator");
  EXPECT_NE(grown["record_sha256"], streams["record_sha256"]);
  EXPECT_EQ(grown["record_sha256"], db::SampleStore(b.db).record_hash(id));
  EXPECT_EQ(grown["streams"][2]["sha256"], streams["streams"][1]["sha256"]) << "terminal.imu did not change";

  const auto lines = [](const std::string& csv) { return std::count(csv.begin(), csv.end(), '\n'); };
  const std::string all = b.service->stream_csv(id, "terminal.imu", std::numeric_limits<std::int64_t>::min(),
                                                std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(all, b.service->record_csv(id));
  // The second dwell alone.
  const std::string second = b.service->stream_csv(id, "terminal.imu", steps[1]["t_start_ns"], steps[1]["t_end_ns"]);
  EXPECT_GT(lines(second), 1000);
  EXPECT_LT(lines(second), lines(all) / 3);
  EXPECT_NE(second.find(",bias-1,four_position,+z,90,"), std::string::npos);
  EXPECT_EQ(second.find(",bias-0,"), std::string::npos);
  EXPECT_THROW(b.service->stream_csv(id, "simulator.truth", 0, 1), server::jobs::Refusal);
  EXPECT_THROW(b.service->stream_csv(id, "terminal.imu", 10, 1), server::jobs::Refusal);
}

// An interrupted job (the server stopped during it) resumes from its last
// completed step: the steps recorded before are kept and not recorded again,
// every sample recorded before stays in the record, and the job completes with
// results that agree with the truth. A job that is not interrupted cannot be
// resumed or closed.
TEST(JobResume, AnInterruptedJobContinuesAfterItsCompletedSteps) {
  jobtest::JobBench b(100.0, gyro_truth());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias"],
      "params": {"bias": {"dwell_s": 40, "settle_s": 1}}})"),
                               "tester");
  const std::int64_t id = job["id"];
  db::StepRepository steps(b.db);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (steps.for_job(id).size() < 2 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_GE(steps.for_job(id).size(), 2u);
  b.service->shutdown();  // as at a server stop: the running job is interrupted, its devices left safe
  EXPECT_EQ(b.service->get(id)["state"], "interrupted");
  const auto before = steps.for_job(id);
  ASSERT_LT(before.size(), 4u) << "interrupted before the last step";
  const auto samples_before = db::SampleStore(b.db).count_imu(id, "terminal.imu");
  EXPECT_GT(samples_before, 0);

  // The server starts again on the same database.
  b.service = std::make_unique<server::jobs::JobService>(b.db, b.events);
  b.service->add_station(app::virtual_station_entry(*b.vs));
  EXPECT_THROW(b.service->close(id + 1000, "tester", "no such job"), server::jobs::Refusal);
  json resumed = b.service->resume(id, "tester");
  EXPECT_TRUE(resumed["state"] == "queued" || resumed["state"] == "running") << resumed.dump(2);
  EXPECT_THROW(b.service->resume(id, "tester"), server::jobs::Refusal) << "it is no longer interrupted";
  const json done = b.wait_finished(id, std::chrono::seconds(120));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_THROW(b.service->close(id, "tester", "too late"), server::jobs::Refusal);

  const auto after = steps.for_job(id);
  ASSERT_EQ(after.size(), 4u);
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(after[i].seq, before[i].seq);
    EXPECT_EQ(after[i].t_start_ns, before[i].t_start_ns) << "a completed step is kept, not recorded again";
  }
  for (std::size_t i = 0; i < after.size(); ++i) {
    EXPECT_EQ(after[i].seq, static_cast<int>(i));
    EXPECT_EQ(after[i].heading_deg, 90.0 * static_cast<double>(i));
  }
  EXPECT_GT(db::SampleStore(b.db).count_imu(id, "terminal.imu"), samples_before) << "nothing recorded was lost";
  for (const json results = b.service->results(id)["results"]; const auto& r : results)
    EXPECT_NEAR(r["value"].get<double>(), core::radps_to_dph(gyro_truth().bias_radps[axis_index(r["axis"])]),
                1.5 * r["U"].get<double>())
        << r.dump();
}

// Closing an interrupted job ends it with the reason; its record is kept.
TEST(JobResume, AnInterruptedJobCanBeClosedWithAReason) {
  jobtest::JobBench b(100.0, gyro_truth());
  const std::int64_t id = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias"],
      "params": {"bias": {"dwell_s": 40, "settle_s": 1}}})"), "tester")["id"];
  db::StepRepository steps(b.db);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (steps.for_job(id).empty() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  b.service->shutdown();
  b.service = std::make_unique<server::jobs::JobService>(b.db, b.events);
  b.service->add_station(app::virtual_station_entry(*b.vs));
  const json closed = b.service->close(id, "tester", "terminal returned to the customer");
  EXPECT_EQ(closed["state"], "cancelled");
  EXPECT_NE(closed["message"].get<std::string>().find("terminal returned to the customer"), std::string::npos);
  EXPECT_GT(db::SampleStore(b.db).count_imu(id, "terminal.imu"), 0);
  EXPECT_THROW(b.service->resume(id, "tester"), server::jobs::Refusal);
}

// Bias stability from one static record: with white gyro noise only (the
// terminal's ARW), B_s over τ is ARW/√τ and the Allan deviation's angle random
// walk is the configured ARW, each within its U; the static step is on the record.
TEST(TableItems, BiasStabilityFromAStaticRecord) {
  core::GyroErrorModel g = gyro_truth();
  g.arw_radpsqrts = core::dpsh_to_radpssqrt(0.05);
  jobtest::JobBench b(200.0, g);
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias_stability"],
      "params": {"bias_stability": {"duration_s": 300, "settle_s": 2, "smoothing_s": 1}}})"),
                               "tester");
  const std::int64_t id = job["id"];
  ASSERT_EQ(job["deviations"].size(), 1u) << "a 300 s record instead of about an hour: " << job.dump(2);
  const json done = b.wait_finished(id, std::chrono::seconds(240));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  const double arw_dpsh = 0.05;
  const double bs_truth_dph = arw_dpsh * 60.0 / std::sqrt(1.0);  // °/h over 1 s: N[°/√h]·60/√τ[s]
  // Both are Type A-dominated 95 % intervals, three axes each: checked at 1.5 U
  // (≈ 3σ), so that a correct estimator fails this test about once in 150 runs
  // rather than once in seven.
  std::map<std::string, int> seen;
  for (const json results = b.service->results(id)["results"]; const auto& r : results) {
    const std::string q = r["quantity"];
    ++seen[q];
    if (q == "gyro_bias_stability_dph") {
      EXPECT_NEAR(r["value"].get<double>(), bs_truth_dph, 1.5 * r["U"].get<double>()) << r.dump();
    }
    if (q == "angle_random_walk_dpsh") {
      EXPECT_NEAR(r["value"].get<double>(), arw_dpsh, 1.5 * r["U"].get<double>()) << r.dump();
    }
    if (q == "accel_bias_stability_mps2") {
      EXPECT_GE(r["value"].get<double>(), 0.0);
    }
  }
  EXPECT_EQ(seen["gyro_bias_stability_dph"], 3);
  EXPECT_EQ(seen["accel_bias_stability_mps2"], 3);
  EXPECT_EQ(seen["angle_random_walk_dpsh"], 3);
  EXPECT_EQ(seen["bias_instability_dph"], 3);
  const auto steps = db::StepRepository(b.db).for_job(id);
  ASSERT_EQ(steps.size(), 1u);
  EXPECT_EQ(steps[0].kind, "static");
  EXPECT_NEAR(core::seconds_between(steps[0].t_start_ns, steps[0].t_end_ns), 300.0, 0.05);
}

// Guards the plan and the ETA: every item in the station's order with its
// planned device time and state, the ETA while the job runs (none while it
// waits for the operator), all done at the end.
TEST(JobPlan, ItemsWithTheirStateAndAnEta) {
  jobtest::JobBench b(20.0, {});
  const json created = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias", "appearance"],
      "params": {"bias": {"dwell_s": 30, "settle_s": 0}}})"), "tester");
  const std::int64_t id = created["id"];
  ASSERT_TRUE(created.contains("plan")) << created.dump(2);
  const json& items = created["plan"]["items"];
  ASSERT_EQ(items.size(), 2u);
  EXPECT_EQ(items[0]["item"], "appearance") << "the checklist runs first";
  EXPECT_EQ(items[1]["item"], "bias");
  EXPECT_GE(items[1]["planned_s"].get<double>(), 4 * 30.0) << "four dwells of 30 s";
  EXPECT_DOUBLE_EQ(created["plan"]["planned_s"].get<double>(),
                   items[0]["planned_s"].get<double>() + items[1]["planned_s"].get<double>());

  // The checklist: waiting for the operator, no ETA.
  json j = b.service->get(id);
  for (int i = 0; i < 500 && j["state"] != "awaiting_operator"; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    j = b.service->get(id);
  }
  ASSERT_EQ(j["state"], "awaiting_operator");
  EXPECT_EQ(j["plan"]["items"][0]["state"], "running");
  EXPECT_EQ(j["plan"]["items"][1]["state"], "pending");
  EXPECT_TRUE(j["plan"]["eta"].is_null());
  // Answer every line as it comes, then watch the bias run with an ETA.
  bool saw_eta = false;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < until) {
    const json prompts = b.service->prompts(id)["prompts"];
    for (const auto& p : prompts)
      if (!p["answered"].get<bool>()) b.service->answer_prompt(id, p["id"], "pass", "", "alice");
    j = b.service->get(id);
    if (j["state"] == "running" && j["plan"]["items"][1]["state"] == "running" && j["plan"]["eta"].is_string()) {
      EXPECT_EQ(j["plan"]["items"][0]["state"], "done");
      saw_eta = true;
    }
    if (j["state"] == "done" || j["state"] == "failed") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_EQ(j["state"], "done") << j.dump(2);
  EXPECT_TRUE(saw_eta) << "an ETA while the bias ran";
  for (const auto& it : j["plan"]["items"]) EXPECT_EQ(it["state"], "done");
  EXPECT_TRUE(j["plan"]["eta"].is_null());
}
