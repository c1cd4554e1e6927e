// System test: the real `navcal` binary, started as a lab would start it, with the
// virtual station at high speed; everything goes through HTTP.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "serve_test_support.hpp"

namespace fs = std::filesystem;
namespace http = boost::beast::http;
using nlohmann::json;
using namespace navcal::systemtest;

// Guards the issue's end-to-end contract: credentials, refusals as problem+json,
// the scale-factor job over the API, and results that agree with the virtual
// station's published truth within their stated U.
TEST(ServeSystem, ScaleFactorJobOverHttp) {
  const fs::path dir = fs::temp_directory_path() / ("navcal-system-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string token_out = run_capture(std::string(NAVCAL_BIN) + " token create --data-dir " + dir.string() + " --role operator");
  const std::string token = token_out.substr(0, token_out.find_first_of("\r\n"));
  ASSERT_EQ(token.rfind("nvc_", 0), 0u) << token_out;

  Server srv(dir);
  // The token was created before the first start, so there were no users yet: the admin line appears.
  EXPECT_GE(srv.admin_password().size(), 16u);
  const int port = srv.port();
  // Every request of the test: a transport failure reports the server's state and output.
  const auto call = [&](http::verb verb, const std::string& target, const std::string& tok, const std::string& body = "") {
    try {
      return request(port, verb, target, tok, body);
    } catch (const std::exception& e) {
      ADD_FAILURE() << target << ": " << e.what() << "\n" << srv.diagnostics();
      throw;
    }
  };

  auto health = call(http::verb::get, "/api/v1/health", "");
  EXPECT_EQ(health.status, 200);
  EXPECT_EQ(health.j()["status"], "ok");

  auto anon = call(http::verb::get, "/api/v1/jobs", "");
  EXPECT_EQ(anon.status, 401);
  EXPECT_NE(anon.content_type.find("application/problem+json"), std::string::npos);

  auto bad_station = call(http::verb::post, "/api/v1/jobs", token, R"({"station": "nowhere", "items": ["scale_factor"]})");
  EXPECT_EQ(bad_station.status, 404);
  EXPECT_EQ(bad_station.j()["field"], "/station");
  auto bad_item = call(http::verb::post, "/api/v1/jobs", token, R"({"station": "virtual-1", "items": ["teleport"]})");
  EXPECT_EQ(bad_item.status, 400);
  EXPECT_EQ(bad_item.j()["field"], "/items/0");
  auto too_fast = call(http::verb::post, "/api/v1/jobs", token,
                          R"({"station": "virtual-1", "items": ["scale_factor"], "params": {"scale_factor": {"rates_dps": [10, 450]}}})");
  EXPECT_EQ(too_fast.status, 400);
  EXPECT_EQ(too_fast.j()["field"], "/params/scale_factor/rates_dps/1");
  auto malformed = call(http::verb::post, "/api/v1/jobs", token, R"({"station": )");
  EXPECT_EQ(malformed.status, 400);
  EXPECT_NE(malformed.content_type.find("application/problem+json"), std::string::npos);

  auto station = call(http::verb::get, "/api/v1/stations/virtual-1", token);
  ASSERT_EQ(station.status, 200) << station.body;
  const json truth = station.j()["validation_truth"]["terminal"]["gyro"]["scale_factor_ppm"];
  ASSERT_EQ(truth.size(), 3u);

  auto created = call(http::verb::post, "/api/v1/jobs", token,
                         R"({"station": "virtual-1", "items": ["scale_factor"], "params": {"scale_factor": {"rates_dps": [5, 10, 20, 50, 100, 200]}}})");
  ASSERT_EQ(created.status, 201) << created.body;
  const std::int64_t id = created.j()["id"];

  json job;
  double max_progress = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    job = call(http::verb::get, "/api/v1/jobs/" + std::to_string(id), token).j();
    max_progress = std::max(max_progress, job["progress"].get<double>());
  } while ((job["state"] == "queued" || job["state"] == "running" || job["state"] == "analysing") &&
           std::chrono::steady_clock::now() < deadline);
  ASSERT_EQ(job["state"], "done") << job.dump(2);
  EXPECT_DOUBLE_EQ(max_progress, 1.0);

  auto results = call(http::verb::get, "/api/v1/jobs/" + std::to_string(id) + "/results", token);
  ASSERT_EQ(results.status, 200);
  const json rows = results.j()["results"];
  ASSERT_EQ(rows.size(), 12u) << results.body;
  std::set<std::string> quantities;
  for (const auto& r : rows) {
    quantities.insert(r["quantity"]);
    EXPECT_EQ(r["item"], "scale_factor");
    EXPECT_EQ(r["k"].get<double>() >= 2.0, true);
    if (r["quantity"] == "K_error_ppm") {
      const int axis = r["axis"] == "x" ? 0 : r["axis"] == "y" ? 1 : 2;
      EXPECT_NEAR(r["value"].get<double>(), truth[axis].get<double>(), r["U"].get<double>()) << r.dump();
    }
  }
  EXPECT_EQ(quantities, (std::set<std::string>{"K", "K_error_ppm", "nonlinearity_ppm", "asymmetry_ppm"}));

  EXPECT_EQ(srv.stop(), 0);
  fs::remove_all(dir);
}

namespace {
json wait_done(const std::function<Reply(http::verb, const std::string&)>& get, std::int64_t id,
               std::chrono::seconds limit) {
  json job;
  const auto deadline = std::chrono::steady_clock::now() + limit;
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    job = get(http::verb::get, "/api/v1/jobs/" + std::to_string(id)).j();
  } while ((job["state"] == "queued" || job["state"] == "running" || job["state"] == "analysing") &&
           std::chrono::steady_clock::now() < deadline);
  return job;
}
}  // namespace

// Several stations, each with its own queue: `--virtual-stations 2` runs two
// independent virtual stations whose jobs run at the same time; within one
// station a higher priority goes first, a cancelled queued job never starts, and
// each creation and cancel is audited once.
TEST(ServeSystem, TwoVirtualStationsQueuesAndPriorities) {
  const fs::path dir = fs::temp_directory_path() / ("navcal-system-stations-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string token_out = run_capture(std::string(NAVCAL_BIN) + " token create --data-dir " + dir.string() + " --role operator");
  const std::string token = token_out.substr(0, token_out.find_first_of("\r\n"));
  Server srv(dir, {"--virtual-stations", "2"});
  const auto call = [&](http::verb verb, const std::string& target, const std::string& body = "") {
    try {
      return request(srv.port(), verb, target, token, body);
    } catch (const std::exception& e) {
      ADD_FAILURE() << target << ": " << e.what() << "\n" << srv.diagnostics();
      throw;
    }
  };
  const auto get = [&](http::verb v, const std::string& t) { return call(v, t); };

  const json stations = call(http::verb::get, "/api/v1/stations").j()["stations"];
  ASSERT_EQ(stations.size(), 2u) << stations.dump(2);
  EXPECT_EQ(stations[0]["id"], "virtual-1");
  EXPECT_EQ(stations[1]["id"], "virtual-2");
  EXPECT_NE(stations[0]["devices"][0]["endpoint"], stations[1]["devices"][0]["endpoint"]) << "each its own table";
  EXPECT_EQ(stations[0]["validation_truth"]["terminal"]["seed"].get<int>() + 1,
            stations[1]["validation_truth"]["terminal"]["seed"].get<int>());

  const std::string quick = R"(, "items": ["scale_factor"], "params": {"scale_factor": {"rates_dps": [20, 100], "orientations": ["+z"]}})";
  auto create = [&](const std::string& station, int priority) {
    auto r = call(http::verb::post, "/api/v1/jobs",
                  R"({"station": ")" + station + R"(", "priority": )" + std::to_string(priority) + quick + "}");
    EXPECT_EQ(r.status, 201) << r.body;
    return r.j()["id"].get<std::int64_t>();
  };
  // virtual-1: a (all six rates, the three axes: about 2 s of wall time here)
  // runs first; then c (priority 5) before b (0); d is cancelled while queued.
  auto long_job = call(http::verb::post, "/api/v1/jobs", R"({"station": "virtual-1", "items": ["scale_factor"]})");
  ASSERT_EQ(long_job.status, 201) << long_job.body;
  const auto a = long_job.j()["id"].get<std::int64_t>();
  // on2: as long as a, so that the two stations' runs overlap however the two
  // runners are scheduled on a loaded machine.
  auto long_job_2 = call(http::verb::post, "/api/v1/jobs", R"({"station": "virtual-2", "items": ["scale_factor"]})");
  ASSERT_EQ(long_job_2.status, 201) << long_job_2.body;
  const auto on2 = long_job_2.j()["id"].get<std::int64_t>();
  const auto b = create("virtual-1", 0);
  const auto c = create("virtual-1", 5);
  const auto d = create("virtual-1", 9);
  auto cancelled = call(http::verb::post, "/api/v1/jobs/" + std::to_string(d) + "/cancel");
  ASSERT_EQ(cancelled.status, 200) << cancelled.body;
  EXPECT_EQ(cancelled.j()["state"], "cancelled") << "d was still queued behind a";
  EXPECT_EQ(call(http::verb::get, "/api/v1/jobs/" + std::to_string(a)).j()["priority"], 0);

  for (auto id : {a, on2, b, c}) {
    const json job = wait_done(get, id, std::chrono::minutes(5));
    ASSERT_EQ(job["state"], "done") << job.dump(2) << srv.diagnostics();
  }
  const auto started = [&](std::int64_t id) {
    return call(http::verb::get, "/api/v1/jobs/" + std::to_string(id)).j()["started_at"].get<std::string>();
  };
  EXPECT_LT(started(c), started(b)) << "priority 5 ran before the earlier priority 0";
  // The two stations ran at the same time: a's run and on2's overlap (ISO-8601 UTC
  // strings of one format compare as times).
  const auto finished = [&](std::int64_t id) {
    return call(http::verb::get, "/api/v1/jobs/" + std::to_string(id)).j()["finished_at"].get<std::string>();
  };
  EXPECT_LT(started(a), finished(on2));
  EXPECT_LT(started(on2), finished(a));
  const json dj = call(http::verb::get, "/api/v1/jobs/" + std::to_string(d)).j();
  EXPECT_EQ(dj["state"], "cancelled");
  EXPECT_TRUE(dj["started_at"].is_null()) << "a cancelled queued job never starts";
  // The record over the API: steps, streams, a window of the CSV.
  const std::string base = "/api/v1/jobs/" + std::to_string(a);
  const json steps = call(http::verb::get, base + "/steps").j()["steps"];
  ASSERT_EQ(steps.size(), 36u) << steps.dump(2);
  EXPECT_EQ(steps[0]["kind"], "rate");
  const json streams = call(http::verb::get, base + "/streams").j()["streams"];
  ASSERT_EQ(streams.size(), 2u) << streams.dump() << ": the IMU samples and the environment readings";
  EXPECT_EQ(streams[0]["name"], "environment");
  EXPECT_EQ(streams[1]["name"], "terminal.imu");
  EXPECT_EQ(streams[1]["sha256"].get<std::string>().size(), 64u);
  const auto window = call(http::verb::get, base + "/streams/terminal.imu.csv?from_ns=" +
                                                std::to_string(steps[1]["t_start_ns"].get<std::int64_t>()) +
                                                "&to_ns=" + std::to_string(steps[1]["t_end_ns"].get<std::int64_t>()));
  ASSERT_EQ(window.status, 200) << window.body;
  EXPECT_NE(window.content_type.find("text/csv"), std::string::npos);
  EXPECT_TRUE(window.body.starts_with("time_s,step,test,"));
  EXPECT_NE(window.body.find(",scale_factor-1,rate,"), std::string::npos);
  EXPECT_EQ(window.body.find(",scale_factor-0,"), std::string::npos) << "only the window";
  EXPECT_EQ(call(http::verb::get, base + "/streams/simulator.truth.csv").status, 404);
  const auto bad_window = call(http::verb::get, base + "/streams/terminal.imu.csv?from_ns=yesterday");
  EXPECT_EQ(bad_window.status, 400);
  EXPECT_EQ(bad_window.j()["field"], "from_ns");

  // Each station's results agree with its own terminal's truth.
  for (const auto& [id, idx] : {std::pair{a, 0}, std::pair{on2, 1}}) {
    const json truth = stations[idx]["validation_truth"]["terminal"]["gyro"]["scale_factor_ppm"];
    const json rows = call(http::verb::get, "/api/v1/jobs/" + std::to_string(id) + "/results").j()["results"];
    int checked = 0;
    for (const auto& r : rows)
      if (r["quantity"] == "K_error_ppm" && r["axis"] == "z") {
        EXPECT_NEAR(r["value"].get<double>(), truth[2].get<double>(), r["U"].get<double>()) << r.dump();
        ++checked;
      }
    EXPECT_EQ(checked, 1) << rows.dump(2);
  }
  EXPECT_EQ(srv.stop(), 0);

  const std::string db = (dir / "navcal.db").string();
  EXPECT_EQ(run_capture("sqlite3 " + db + " \"SELECT count(*) FROM audit_log WHERE action = 'job.create'\""), "5\n")
      << "each creation audited once";
  EXPECT_EQ(run_capture("sqlite3 " + db + " \"SELECT count(*) FROM audit_log WHERE action = 'job.cancel'\""), "1\n")
      << "the cancel audited once";
  fs::remove_all(dir);
}

// A kill -9 in the middle of a recording: after the restart the job is
// interrupted, every sample committed before the kill is still in its record,
// the database passes its integrity check, and the resumed job completes from
// its last completed step with results that agree with the station's truth.
TEST(ServeSystem, KillNineDuringARecordingThenResume) {
  const fs::path dir = fs::temp_directory_path() / ("navcal-system-kill-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string token_out = run_capture(std::string(NAVCAL_BIN) + " token create --data-dir " + dir.string() + " --role operator");
  const std::string token = token_out.substr(0, token_out.find_first_of("\r\n"));
  const std::vector<std::string> slow = {"--virtual-speed", "20"};
  auto srv = std::make_unique<Server>(dir, slow);
  const auto call = [&](http::verb verb, const std::string& target, const std::string& body = "") {
    try {
      return request(srv->port(), verb, target, token, body);
    } catch (const std::exception& e) {
      ADD_FAILURE() << target << ": " << e.what() << "\n" << srv->diagnostics();
      throw;
    }
  };
  const json truth = call(http::verb::get, "/api/v1/stations/virtual-1").j()["validation_truth"]["terminal"]["gyro"]["bias_dph"];
  auto created = call(http::verb::post, "/api/v1/jobs",
                      R"({"station": "virtual-1", "items": ["bias"], "params": {"bias": {"dwell_s": 60, "settle_s": 2}}})");
  ASSERT_EQ(created.status, 201) << created.body;
  const std::int64_t id = created.j()["id"];
  const std::string base = "/api/v1/jobs/" + std::to_string(id);

  // Kill it once the first position is recorded and the second is under way.
  std::size_t steps_before = 0;
  for (int i = 0; i < 600 && steps_before < 1; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    steps_before = call(http::verb::get, base + "/steps").j()["steps"].size();
  }
  ASSERT_GE(steps_before, 1u);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const json streams_before = call(http::verb::get, base + "/streams").j()["streams"];
  std::int64_t committed = -1;
  for (const auto& s : streams_before)
    if (s["name"] == "terminal.imu") committed = s["count"];
  ASSERT_GE(committed, 0) << streams_before.dump();
  steps_before = call(http::verb::get, base + "/steps").j()["steps"].size();
  ASSERT_LT(steps_before, 4u) << "the kill falls inside the recording";
  srv->kill9();

  EXPECT_EQ(run_capture("sqlite3 " + (dir / "navcal.db").string() + " 'PRAGMA integrity_check'"), "ok\n");
  srv = std::make_unique<Server>(dir, slow, /*first_start=*/false);
  json job = call(http::verb::get, base).j();
  ASSERT_EQ(job["state"], "interrupted") << job.dump(2);
  // The IMU samples of the record (beside the environment readings).
  const auto imu_count = [&] {
    const json streams = call(http::verb::get, base + "/streams").j()["streams"];
    for (const auto& s : streams)
      if (s["name"] == "terminal.imu") return s["count"].get<std::int64_t>();
    return std::int64_t{-1};
  };
  EXPECT_GE(imu_count(), committed)
      << "no committed sample is lost";
  EXPECT_EQ(call(http::verb::get, base + "/steps").j()["steps"].size(), steps_before);

  auto resumed = call(http::verb::post, base + "/resume");
  ASSERT_EQ(resumed.status, 200) << resumed.body;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    job = call(http::verb::get, base).j();
  } while (job["state"] != "done" && job["state"] != "failed" && std::chrono::steady_clock::now() < deadline);
  ASSERT_EQ(job["state"], "done") << job.dump(2) << srv->diagnostics();
  EXPECT_EQ(call(http::verb::get, base + "/steps").j()["steps"].size(), 4u);
  EXPECT_GT(imu_count(), committed);
  const json rows = call(http::verb::get, base + "/results").j()["results"];
  ASSERT_EQ(rows.size(), 3u) << rows.dump(2);
  // The bias's U is Type A (the terminal's ARW over the dwells), a 95 % interval
  // on each of three axes: checked at 1.5 U (about 3σ).
  for (const auto& r : rows) {
    const int axis = r["axis"] == "x" ? 0 : r["axis"] == "y" ? 1 : 2;
    EXPECT_NEAR(r["value"].get<double>(), truth[axis].get<double>(), 1.5 * r["U"].get<double>()) << r.dump();
  }
  EXPECT_EQ(srv->stop(), 0);
  fs::remove_all(dir);
}
