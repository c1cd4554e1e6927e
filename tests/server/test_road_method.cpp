// The road method (§7.2.5.2, §7.2.6 road) through the routes: a job with
// position and attitude on the road waits for its two logs, takes them as
// uploads (format detected, size capped, refused when unreadable, never
// replaced), stores them as streams of its record and analyses them with the
// entry point of `navcal analyze road`; the exported streams give the same
// figures to the last bit.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <set>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "http_test_bench.hpp"
#include "road_logs.hpp"
#include "route_calls.hpp"
#include "navcal/core/record_compare.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/formats/record_reader.hpp"
#include "navcal/server/routes.hpp"

using namespace navcal;
using namespace navcal::httptest;
using nlohmann::json;
using server::Router;
using server::RouterConfig;

namespace {

constexpr const char* kRoadJob =
    R"({"station": "virtual-1", "items": ["position", "attitude"],
        "params": {"position": {"method": "road"}, "attitude": {"method": "road"},
                   "road": {"lever_arm_enu_m": [0, 0, 0], "u_position_m": [0.02, 0.02, 0.03]}}})";

class RoadMethod : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    bench_ = new HttpBench("road");
    token_ = new std::string(bench_->auth->create_token("lims", "operator"));
  }
  static void TearDownTestSuite() {
    delete token_;
    delete bench_;
  }
  void SetUp() override { router_ = std::make_unique<Router>(RouterConfig{}, *bench_->service, *bench_->auth); }

  server::HttpResponse call(const std::string& method, const std::string& target, std::string body = {},
                            const std::string& token = *token_) {
    return router_->handle(request(method, target, {{"Authorization", "Bearer " + token}}, std::move(body)));
  }
  std::int64_t create(const std::string& body) {
    const auto r = call("POST", "/api/v1/jobs", body);
    EXPECT_EQ(r.status, 201) << r.body;
    return body_of(r)["id"].get<std::int64_t>();
  }
  json wait_state(std::int64_t id, const std::string& state, std::chrono::seconds limit = std::chrono::seconds(60)) {
    const auto until = std::chrono::steady_clock::now() + limit;
    json j;
    while (std::chrono::steady_clock::now() < until) {
      j = body_of(call("GET", "/api/v1/jobs/" + std::to_string(id)));
      if (j["state"] == state) return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ADD_FAILURE() << "job " << id << " did not reach " << state << ": " << j.dump(2);
    return j;
  }

  static HttpBench* bench_;
  static std::string* token_;
  std::unique_ptr<Router> router_;
};
HttpBench* RoadMethod::bench_ = nullptr;
std::string* RoadMethod::token_ = nullptr;

const json* find(const json& results, const std::string& item, const std::string& axis, const std::string& q) {
  for (const auto& r : results)
    if (r["item"] == item && r["axis"] == axis && r["quantity"] == q) return &r;
  return nullptr;
}

}  // namespace

TEST_F(RoadMethod, TwoUploadedLogsAreAnalysedAsNavcalAnalyzeRoad) {
  const auto logs = roadtest::road_logs(1500, 0.5, 0.3, 0.1);
  const std::int64_t id = create(kRoadJob);
  const std::string base = "/api/v1/jobs/" + std::to_string(id);
  // It waits for the operator, saying what to upload.
  const json waiting = wait_state(id, "awaiting_operator");
  EXPECT_NE(waiting["message"].get<std::string>().find("reference log"), std::string::npos) << waiting.dump();

  expect_problem(call("POST", base + "/uploads/other", logs.terminal), 404);
  expect_problem(call("POST", base + "/uploads/terminal", ""), 400);
  const json garbage = expect_problem(call("POST", base + "/uploads/terminal", std::string(5000, 'x') + "\n"), 400);
  EXPECT_NE(garbage["detail"].get<std::string>().find("terminal log"), std::string::npos) << garbage.dump();
  expect_problem(call("POST", base + "/uploads/terminal?format=excel", logs.terminal), 400, "format");
  expect_problem(call("POST", base + "/uploads/terminal?gps_week=x", logs.terminal), 400, "gps_week");

  auto r = call("POST", base + "/uploads/terminal", logs.terminal);
  ASSERT_EQ(r.status, 201) << r.body;
  const json t = body_of(r);
  EXPECT_EQ(t["format"], "gpfpd");
  EXPECT_EQ(t["epochs"], 1500);
  EXPECT_EQ(t["bytes"], logs.terminal.size());
  EXPECT_EQ(t["sha256"].get<std::string>().size(), 64u);
  EXPECT_EQ(t["rejected_lines"], 0);
  // A log is never replaced.
  const json again = expect_problem(call("POST", base + "/uploads/terminal", logs.terminal), 409);
  EXPECT_NE(again["detail"].get<std::string>().find("never rewritten"), std::string::npos);
  EXPECT_EQ(body_of(call("GET", base))["state"], "awaiting_operator") << "one log is not enough";

  r = call("POST", base + "/uploads/reference", logs.reference);
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(body_of(r)["format"], "inspvax");
  const json done = wait_state(id, "done");

  const json results = body_of(call("GET", base + "/results"))["results"];
  const json* p = find(results, "position", "3d", "deviation_m");
  ASSERT_NE(p, nullptr) << results.dump(1);
  EXPECT_NEAR((*p)["value"].get<double>(), std::hypot(0.5, 0.3), 2e-3);
  EXPECT_GT((*p)["U"].get<double>(), 0.0);
  EXPECT_FALSE(p->contains("run")) << "one drive, no runs";
  ASSERT_NE(find(results, "position", "v", "vertical_rms_m"), nullptr);
  EXPECT_NEAR((*find(results, "position", "v", "vertical_rms_m"))["value"].get<double>(), 0.3, 2e-3);
  EXPECT_NEAR((*find(results, "position", "h", "horizontal_rms_m"))["value"].get<double>(), 0.5, 2e-3);
  ASSERT_NE(find(results, "attitude", "heading", "rms_deg"), nullptr);
  EXPECT_NEAR((*find(results, "attitude", "heading", "rms_deg"))["value"].get<double>(), 0.1, 2e-3);
  const json* a = find(results, "attitude", "3d", "deviation_deg");
  ASSERT_NE(a, nullptr);

  // The record: both logs as streams, their uploads described, one road_log step.
  const json streams = body_of(call("GET", base + "/streams"))["streams"];
  std::set<std::string> names;
  for (const auto& s : streams) names.insert(s["name"].get<std::string>());
  EXPECT_TRUE(names.count("road.reference") && names.count("road.terminal") && names.count("uploads")) << streams.dump();
  const json steps = body_of(call("GET", base + "/steps"))["steps"];
  ASSERT_EQ(steps.size(), 1u) << steps.dump();
  EXPECT_EQ(steps[0]["kind"], "road_log");
  EXPECT_EQ(steps[0]["params"]["uploads"].size(), 2u);

  // The exported streams, read back and compared by core::road_test as
  // `navcal analyze road` does, give the job's figures to the last bit.
  const auto read = [&](const std::string& name) {
    const auto csv = call("GET", base + "/streams/" + name + ".csv");
    EXPECT_EQ(csv.status, 200);
    return drivers::formats::read_record(csv.body, drivers::formats::Format::Csv).nav;
  };
  core::RoadTestOptions ro;
  ro.compare.reference_uncertainty.position_enu_m = {0.02, 0.02, 0.03};
  ro.compare.reference_uncertainty.velocity_enu_mps = Eigen::Vector3d::Constant(0.01);
  ro.compare.reference_uncertainty.attitude_rad = {core::deg_to_rad(0.02), core::deg_to_rad(0.01), core::deg_to_rad(0.01)};
  ro.compare.reference_uncertainty.time_tag_s = 0.001;
  ro.compare.reference_uncertainty.lever_arm_m = 0.005;
  const auto offline = core::road_test(read("road.terminal"), read("road.reference"), ro);
  EXPECT_EQ((*p)["value"].get<double>(), offline.position_deviation_m);
  EXPECT_EQ((*a)["value"].get<double>(), core::rad_to_deg(offline.attitude_deviation_rad));
  EXPECT_EQ((*p)["U"].get<double>(), offline.run.position.budget.expanded_uncertainty());

  // The record is closed once the job has finished acquiring.
  expect_problem(call("POST", base + "/uploads/reference", logs.reference), 409);
}

// A log is stored with its `uploads` event in one transaction: the runner,
// which waits for both logs, sees a whole log or none of it. It used to store
// block by block, and a runner that looked between two blocks analysed the
// part already there ("the reference does not cover the terminal's span").
TEST_F(RoadMethod, TheRunnerSeesAWholeLogOrNoneOfIt) {
  const auto logs = roadtest::road_logs(12000, 0.4, -0.25, 0.15);
  const std::int64_t id = create(kRoadJob);
  const std::string base = "/api/v1/jobs/" + std::to_string(id);
  wait_state(id, "awaiting_operator");
  ASSERT_EQ(call("POST", base + "/uploads/terminal", logs.terminal).status, 201);

  std::atomic<bool> uploaded{false};
  std::set<std::int64_t> seen;
  std::thread watcher([&] {
    db::SampleStore store(bench_->db);
    while (!uploaded.load()) seen.insert(store.count(id, "road.reference"));
    seen.insert(store.count(id, "road.reference"));
  });
  const auto r = call("POST", base + "/uploads/reference", logs.reference);
  uploaded = true;
  watcher.join();
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t n = body_of(r)["epochs"];
  for (const auto c : seen) EXPECT_TRUE(c == 0 || c == n) << "a part of the log was visible: " << c << " of " << n;
  EXPECT_TRUE(seen.count(n));
  const json done = wait_state(id, "done");
  EXPECT_EQ(done["state"], "done") << done.dump(2);
}

TEST_F(RoadMethod, UploadsBeforeTheJobStartsAndRefusals) {
  const auto logs = roadtest::road_logs(1300, 0.2, 0.0, 0.0);
  // A job that measures nothing on the road takes no log.
  const std::int64_t table = create(kSmallJob);
  const json no_road = expect_problem(call("POST", "/api/v1/jobs/" + std::to_string(table) + "/uploads/terminal", logs.terminal), 409);
  EXPECT_NE(no_road["detail"].get<std::string>().find("road"), std::string::npos);
  expect_problem(call("POST", "/api/v1/jobs/999999/uploads/terminal", logs.terminal), 404);
  ASSERT_EQ(call("POST", "/api/v1/jobs/" + std::to_string(table) + "/cancel").status, 200);  // the station is free again

  // Position on the road alone; the IMU log is no navigation record.
  const std::int64_t id = create(R"({"station": "virtual-1", "items": ["position"],
                                      "params": {"position": {"method": "road"}}})");
  const std::string base = "/api/v1/jobs/" + std::to_string(id);
  const std::string imu = "$GTIMU,2345,100000.000,0.1,0.2,0.3,0.01,0.02,9.8,25.0*00\r\n";
  const json not_nav = expect_problem(call("POST", base + "/uploads/reference", imu), 400);
  EXPECT_NE(not_nav["detail"].get<std::string>().find("reference log"), std::string::npos) << not_nav.dump();
  ASSERT_EQ(call("POST", base + "/uploads/reference", logs.reference).status, 201);
  ASSERT_EQ(call("POST", base + "/uploads/terminal", logs.terminal).status, 201);
  wait_state(id, "done");
  const json results = body_of(call("GET", base + "/results"))["results"];
  ASSERT_NE(find(results, "position", "3d", "deviation_m"), nullptr) << results.dump(1);
  EXPECT_NEAR((*find(results, "position", "3d", "deviation_m"))["value"].get<double>(), 0.2, 2e-3);
  EXPECT_EQ(find(results, "attitude", "3d", "deviation_deg"), nullptr) << "attitude was not asked for";
}

TEST_F(RoadMethod, TheUploadCapIsItsOwn) {
  RouterConfig cfg;
  cfg.max_body_bytes = 64;
  cfg.max_upload_bytes = 1000;
  Router router(cfg, *bench_->service, *bench_->auth);
  EXPECT_EQ(router.body_limit_for("/api/v1/jobs/12/uploads/terminal?format=auto"), 1000u);
  EXPECT_EQ(router.body_limit_for("/api/v1/jobs/12/uploads/terminal/x"), 64u);
  EXPECT_EQ(router.body_limit_for("/api/v1/jobs"), 64u);
  EXPECT_EQ(router.body_limit_for("/api/v1/jobs/12/cancel"), 64u);
  // Before a large body is read, its header must admit it: an operator's POST.
  EXPECT_FALSE(router.admit_large_body(request("POST", "/api/v1/jobs/12/uploads/terminal", {{"Authorization", "Bearer " + *token_}})));
  const auto anonymous = router.admit_large_body(request("POST", "/api/v1/jobs/12/uploads/terminal"));
  ASSERT_TRUE(anonymous.has_value());
  EXPECT_EQ(anonymous->status, 401);
  EXPECT_TRUE(anonymous->close_connection);
  const auto wrong_token = router.admit_large_body(request("POST", "/api/v1/jobs/12/uploads/terminal", {{"Authorization", "Bearer nope"}}));
  ASSERT_TRUE(wrong_token.has_value());
  EXPECT_EQ(wrong_token->status, 401);
  const auto get = router.admit_large_body(request("GET", "/api/v1/jobs/12/uploads/terminal", {{"Authorization", "Bearer " + *token_}}));
  ASSERT_TRUE(get.has_value());
  EXPECT_EQ(get->status, 405);
  const auto r = router.handle(request("POST", "/api/v1/jobs/12/uploads/terminal", {{"Authorization", "Bearer " + *token_}},
                                       std::string(1001, 'x')));
  const json p = expect_problem(r, 413);
  EXPECT_NE(p["detail"].get<std::string>().find("--max-upload-mb"), std::string::npos) << p.dump();
}
