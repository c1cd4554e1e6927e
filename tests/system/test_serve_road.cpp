// System test of the road method through the REST API of the real binary: a
// job with position and attitude on the road, its two logs uploaded as a LIMS
// would (the terminal's over the 1 MiB cap of a JSON body), analysed; the
// results agree exactly with `navcal analyze road` run on the job's own
// exported streams, and within a micrometre with it run on the raw logs.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "../server/road_logs.hpp"
#include "serve_test_support.hpp"

using namespace navcal::systemtest;

namespace {
std::string write_file(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
  return p.string();
}
const json* find(const json& results, const std::string& item, const std::string& axis, const std::string& q) {
  for (const auto& r : results)
    if (r["item"] == item && r["axis"] == axis && r["quantity"] == q) return &r;
  return nullptr;
}
}  // namespace

TEST(ServeRoad, TwoUploadedLogsAnalysedAsNavcalAnalyzeRoad) {
  const fs::path dir = fs::temp_directory_path() / ("navcal-system-road-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string token_out =
      run_capture(std::string(NAVCAL_BIN) + " token create --data-dir " + (dir / "data").string() + " --role operator");
  const std::string token = token_out.substr(0, token_out.find_first_of("\r\n"));
  Server srv(dir / "data");
  const auto call = [&](http::verb v, const std::string& target, const std::string& body = "") {
    try {
      return request(srv.port(), v, target, token, body);
    } catch (const std::exception& e) {
      ADD_FAILURE() << target << ": " << e.what() << "\n" << srv.diagnostics();
      throw;
    }
  };

  const auto logs = navcal::roadtest::road_logs(12000, 0.4, -0.25, 0.15);
  ASSERT_GT(logs.terminal.size(), 1u << 20) << "over the JSON body cap";
  auto r = call(http::verb::post, "/api/v1/jobs", R"({"station": "virtual-1", "items": ["position", "attitude"],
      "params": {"position": {"method": "road"}, "attitude": {"method": "road"}}})");
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t id = r.j()["id"];
  const std::string base = "/api/v1/jobs/" + std::to_string(id);
  r = call(http::verb::post, base + "/uploads/terminal", logs.terminal);
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["epochs"], 12000);
  r = call(http::verb::post, base + "/uploads/reference", logs.reference);
  ASSERT_EQ(r.status, 201) << r.body;

  json job;
  for (int i = 0; i < 600; ++i) {
    job = call(http::verb::get, base).j();
    if (job["state"] == "done" || job["state"] == "failed") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_EQ(job["state"], "done") << job.dump(2) << srv.diagnostics();
  const json results = call(http::verb::get, base + "/results").j()["results"];
  const json* p = find(results, "position", "3d", "deviation_m");
  const json* a = find(results, "attitude", "3d", "deviation_deg");
  ASSERT_TRUE(p && a) << results.dump(1);
  EXPECT_NEAR((*p)["value"].get<double>(), std::hypot(0.4, 0.25), 2e-3);

  // The job's defaults for the reference's accuracy, given to the CLI as flags.
  const std::string u = " --u-position 0.02,0.02,0.03 --u-velocity 0.01 --u-attitude-deg 0.02,0.01,0.01"
                        " --u-time-tag-s 0.001 --u-lever-arm 0.005 --json";
  const auto analyze = [&](const std::string& ref, const std::string& term) {
    const std::string out = run_capture(std::string(NAVCAL_BIN) + " analyze road --reference " + ref + " --terminal " + term + u);
    const json j = json::parse(out, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << out;
    return j;
  };
  const auto exported = [&](const std::string& name) {
    const auto s = call(http::verb::get, base + "/streams/" + name + ".csv");
    EXPECT_EQ(s.status, 200);
    return write_file(dir / (name + ".csv"), s.body);
  };
  const json offline = analyze(exported("road.reference"), exported("road.terminal"));
  ASSERT_TRUE(offline.contains("position_deviation_m")) << offline.dump();
  EXPECT_EQ((*p)["value"].get<double>(), offline["position_deviation_m"].get<double>());
  EXPECT_EQ((*p)["U"].get<double>(), offline["position_deviation_U_m"].get<double>());
  EXPECT_EQ((*a)["value"].get<double>(), offline["attitude_deviation_deg"].get<double>());
  EXPECT_EQ((*a)["U"].get<double>(), offline["attitude_deviation_U_deg"].get<double>());

  const json raw = analyze(write_file(dir / "ref.log", logs.reference), write_file(dir / "dut.log", logs.terminal));
  EXPECT_NEAR((*p)["value"].get<double>(), raw["position_deviation_m"].get<double>(), 1e-6);
  EXPECT_NEAR((*a)["value"].get<double>(), raw["attitude_deviation_deg"].get<double>(), 1e-6);
  srv.stop();
  fs::remove_all(dir);
}
