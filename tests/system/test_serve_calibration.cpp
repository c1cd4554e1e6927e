// System test of a whole calibration through the REST API only, as a LIMS would
// drive it: a first calibration on two virtual stations at once (the operator's
// checklist answered as a client, every table and simulator item, durations
// shortened and stated as deviations), then a subsequent calibration with only
// its items, its simulator fed the first job's table results. Table results
// agree with each station's published validation truth within their U; the
// simulator results agree exactly with `navcal analyze nav|outage` run on the
// job's own exported streams.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "serve_test_support.hpp"

using namespace navcal::systemtest;

namespace {

#ifdef __OPTIMIZE__
const char* const kSpeed = "50";
#else
const char* const kSpeed = "10";
#endif

const char* const kFirst = R"("kind": "first", "params": {
    "scale_factor": {"rates_dps": [20, 100], "min_record_s": 4, "settle_s": 1},
    "bias": {"dwell_s": 30, "settle_s": 2},
    "accel": {"dwell_s": 15, "settle_s": 2},
    "bias_stability": {"duration_s": 60, "settle_s": 5, "smoothing_s": 1},
    "velocity": {"runs": 2, "wait_s": 60, "record_s": 30, "output_rate_hz": 20},
    "position": {"runs": 2, "wait_s": 60, "record_s": 30},
    "outage_hold": {"aided_s": 90, "after_s": [10, 20]}})";

class Lims {
 public:
  Lims(Server& srv, std::string token) : srv_(srv), token_(std::move(token)) {}
  Reply call(http::verb verb, const std::string& target, const std::string& body = "") {
    try {
      return request(srv_.port(), verb, target, token_, body);
    } catch (const std::exception& e) {
      ADD_FAILURE() << target << ": " << e.what() << "\n" << srv_.diagnostics();
      throw;
    }
  }
  json get(const std::string& target) { return call(http::verb::get, target).j(); }
  /// Answers every open prompt of the job ("fail" with a remark for `fail_id`).
  int answer_prompts(std::int64_t id, const std::string& fail_id = "") {
    int answered = 0;
    const json prompts = get("/api/v1/jobs/" + std::to_string(id) + "/prompts")["prompts"];
    for (const auto& p : prompts) {
      if (p["answered"].get<bool>()) continue;
      const std::string pid = p["id"];
      const std::string body = pid == fail_id ? R"({"answer": "fail", "remark": "scratch on the case"})" : R"({"answer": "pass"})";
      const auto r = call(http::verb::post, "/api/v1/jobs/" + std::to_string(id) + "/prompts/" + pid, body);
      EXPECT_EQ(r.status, 200) << r.body;
      ++answered;
    }
    return answered;
  }

 private:
  Server& srv_;
  std::string token_;
};

bool finished(const std::string& s) { return s == "done" || s == "failed" || s == "cancelled" || s == "interrupted"; }

const json* find(const json& results, const std::string& item, const std::string& axis, const std::string& q, int run = 0) {
  for (const auto& r : results)
    if (r["item"] == item && r["axis"] == axis && r["quantity"] == q && r.value("run", 0) == run) return &r;
  return nullptr;
}

std::string write_file(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p.string();
}

}  // namespace

TEST(ServeCalibration, FirstOnTwoStationsThenSubsequentThroughTheApi) {
  const fs::path dir = fs::temp_directory_path() / ("navcal-system-calibration-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string token_out =
      run_capture(std::string(NAVCAL_BIN) + " token create --data-dir " + (dir / "data").string() + " --role operator");
  Server srv(dir / "data", {"--virtual-stations", "2", "--virtual-speed", kSpeed});
  Lims lims(srv, token_out.substr(0, token_out.find_first_of("\r\n")));

  const json stations = lims.get("/api/v1/stations")["stations"];
  ASSERT_EQ(stations.size(), 2u);
  std::map<std::string, json> truth;
  for (const auto& s : stations) truth[s["id"]] = s["validation_truth"]["terminal"];

  std::map<std::string, std::int64_t> first;
  for (const std::string st : {"virtual-1", "virtual-2"}) {
    const auto r = lims.call(http::verb::post, "/api/v1/jobs", R"({"station": ")" + st + R"(", )" + kFirst + "}");
    ASSERT_EQ(r.status, 201) << r.body;
    first[st] = r.j()["id"];
    EXPECT_EQ(r.j()["kind"], "first");
    EXPECT_EQ(r.j()["items"].size(), 10u);
    EXPECT_FALSE(r.j()["deviations"].empty()) << "shortened durations are stated";
  }
  // The client's loop: answer what the stations ask until both jobs end.
  std::map<std::string, int> answered;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(20);
  for (;;) {
    bool all = true;
    for (const auto& [st, id] : first) {
      const json job = lims.get("/api/v1/jobs/" + std::to_string(id));
      if (job["state"] == "awaiting_operator") answered[st] += lims.answer_prompts(id, st == "virtual-2" ? "appearance.case" : "");
      all = all && finished(job["state"]);
    }
    if (all || std::chrono::steady_clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  for (const auto& [st, id] : first) {
    const json job = lims.get("/api/v1/jobs/" + std::to_string(id));
    ASSERT_EQ(job["state"], "done") << st << ": " << job.dump(2) << srv.diagnostics();
    EXPECT_EQ(answered[st], 6) << "the six checklist lines, answered by the client";
  }
  // The two stations ran at the same time.
  const json j1 = lims.get("/api/v1/jobs/" + std::to_string(first["virtual-1"]));
  const json j2 = lims.get("/api/v1/jobs/" + std::to_string(first["virtual-2"]));
  EXPECT_LT(j1["started_at"].get<std::string>(), j2["finished_at"].get<std::string>());
  EXPECT_LT(j2["started_at"].get<std::string>(), j1["finished_at"].get<std::string>());

  for (const auto& [st, id] : first) {
    SCOPED_TRACE(st);
    const std::string base = "/api/v1/jobs/" + std::to_string(id);
    const json results = lims.get(base + "/results")["results"];
    // The checklist as answered.
    const json* case_line = find(results, "appearance", "case", "pass");
    ASSERT_NE(case_line, nullptr) << results.dump(1);
    EXPECT_EQ((*case_line)["value"].get<double>(), st == "virtual-2" ? 0.0 : 1.0);
    // Table results against the station's published truth (Type A dominated: 1.5 U).
    const json& t = truth[st];
    const char* axes[3] = {"x", "y", "z"};
    int table_checked = 0;
    for (int i = 0; i < 3; ++i) {
      for (const auto& [item, q, want] :
           {std::tuple{"scale_factor", "K_error_ppm", t["gyro"]["scale_factor_ppm"][i].get<double>()},
            std::tuple{"bias", "bias_dph", t["gyro"]["bias_dph"][i].get<double>()},
            std::tuple{"accel", "bias_mps2", t["accel"]["bias_mg"][i].get<double>() * 1e-3 * 9.80665}}) {
        const json* r = find(results, item, axes[i], q);
        ASSERT_NE(r, nullptr) << item << " " << q << " " << axes[i];
        EXPECT_NEAR((*r)["value"].get<double>(), want, 1.5 * (*r)["U"].get<double>()) << r->dump();
        ++table_checked;
      }
    }
    EXPECT_EQ(table_checked, 9);
    for (const char* pair : {"yx", "zx", "xy", "zy", "xz", "yz"}) {
      const json* r = find(results, "misalignment", pair, "misalignment_arcsec");
      ASSERT_NE(r, nullptr) << pair;
      EXPECT_NEAR((*r)["value"].get<double>(), t["gyro"]["misalignment_arcsec"][pair].get<double>(), 1.5 * (*r)["U"].get<double>())
          << r->dump();
    }
    for (const char* ax : axes) EXPECT_NE(find(results, "bias_stability", ax, "angle_random_walk_dpsh"), nullptr) << ax;

    // Simulator results against `navcal analyze` on the exported streams.
    const json steps = lims.get(base + "/steps")["steps"];
    std::map<std::string, std::vector<json>> runs;
    for (const auto& s : steps)
      if (s["kind"] == "simulator_run") runs[s["item"]].push_back(s);
    ASSERT_EQ(runs["velocity"].size(), 2u);
    ASSERT_EQ(runs["position"].size(), 2u);
    ASSERT_EQ(runs["outage_hold"].size(), 1u);
    const auto stream = [&](const std::string& name, std::int64_t from, std::int64_t to) {
      const auto r = lims.call(http::verb::get, base + "/streams/" + name + ".csv?from_ns=" + std::to_string(from) +
                                                    "&to_ns=" + std::to_string(to));
      EXPECT_EQ(r.status, 200) << r.body.substr(0, 300);
      return r.body;
    };
    const std::string u = " --u-position 0.01 --u-velocity 0.001 --u-attitude-deg 0.001 --u-time-tag-s 0.000001 --json";
    for (const std::string item : {"velocity", "position"}) {
      for (const auto& s : runs[item]) {
        const std::int64_t t0 = s["t_start_ns"], t1 = s["t_end_ns"];
        const std::string tag = st + "-" + item + "-" + std::to_string(s["run"].get<int>());
        const std::string term = write_file(dir / (tag + "-terminal.csv"), stream("terminal.nav", t0, t1));
        const std::string ref = write_file(dir / (tag + "-truth.csv"), stream("simulator.truth", t0 - 1'000'000'000, t1 + 1'000'000'000));
        const std::string out = run_capture(std::string(NAVCAL_BIN) + " analyze nav --truth " + ref + " --terminal " + term + u);
        const json a = json::parse(out, nullptr, false);
        ASSERT_FALSE(a.is_discarded()) << out;
        const json& run = a["runs"][0];
        const int k = s["run"];
        if (item == "velocity") {
          const json* r = find(results, "velocity", "3d", "deviation_mps", k);
          ASSERT_NE(r, nullptr);
          EXPECT_EQ((*r)["value"].get<double>(), run["velocity"]["deviation_mps"].get<double>()) << tag;
          EXPECT_EQ((*r)["U"].get<double>(), run["velocity"]["deviation_U_mps"].get<double>()) << tag;
        } else {
          for (const auto& [axis, q, key] : {std::tuple{"3d", "deviation_m", "deviation_m"},
                                             std::tuple{"h", "horizontal_rms_m", "horizontal_rms_m"},
                                             std::tuple{"v", "vertical_rms_m", "vertical_rms_m"}}) {
            const json* r = find(results, "position", axis, q, k);
            ASSERT_NE(r, nullptr) << q;
            EXPECT_EQ((*r)["value"].get<double>(), run["position"][key].get<double>()) << tag << " " << q;
          }
          const json* att = find(results, "attitude", "3d", "deviation_deg", k);
          ASSERT_NE(att, nullptr) << "attitude from the position runs";
          EXPECT_EQ((*att)["value"].get<double>(), run["attitude"]["deviation_deg"].get<double>()) << tag;
        }
      }
    }
    // The hold after the cut: the cut's time tag is on the outage step.
    const json& o = runs["outage_hold"].front();
    const std::int64_t t0 = o["t_start_ns"], t1 = o["t_end_ns"], cut = o["params"]["cut_ns"];
    const std::string term = write_file(dir / (st + "-outage-terminal.csv"), stream("terminal.nav", t0, t1));
    const std::string ref = write_file(dir / (st + "-outage-truth.csv"), stream("simulator.truth", t0 - 1'000'000'000, t1 + 1'000'000'000));
    char tow[64];
    std::snprintf(tow, sizeof tow, "%.9f", static_cast<double>(cut % (604800LL * 1'000'000'000)) * 1e-9);
    const std::string out = run_capture(std::string(NAVCAL_BIN) + " analyze outage --truth " + ref + " --terminal " + term +
                                        " --cut-tow " + tow + " --at 10,20" + u);
    const json a = json::parse(out, nullptr, false);
    ASSERT_FALSE(a.is_discarded()) << out;
    for (const auto& h : a["hold"]) {
      bool matched = false;
      for (const auto& r : results) {
        if (r["item"] != "outage_hold" || r["after_s"] != h["after_s"]) continue;
        // Each of 3d, h, v with its U, as the CLI gives them.
        const std::string key = r["axis"] == "3d" ? "error_3d" : r["axis"] == "h" ? "horizontal" : "vertical";
        const std::string value_key = key == "error_3d" ? "error_3d_m" : key + "_m";
        EXPECT_NEAR(r["value"].get<double>(), h[value_key].get<double>(), 1e-6) << "the cut time as printed to 1 ns";
        ASSERT_TRUE(r["U"].is_number()) << r.dump();
        EXPECT_NEAR(r["U"].get<double>(), h[key + "_U_m"].get<double>(), 1e-6) << r.dump();
        matched = matched || r["axis"] == "3d";
      }
      EXPECT_TRUE(matched) << h.dump();
    }
  }

  // A subsequent calibration: only its items, its simulator fed the first job's table results.
  const auto r = lims.call(http::verb::post, "/api/v1/jobs", R"({"station": "virtual-1", "kind": "subsequent", "params": {
      "velocity": {"runs": 2, "wait_s": 60, "record_s": 20, "output_rate_hz": 20},
      "position": {"runs": 2, "wait_s": 60, "record_s": 20},
      "outage_hold": {"aided_s": 90, "after_s": [10]},
      "simulator": {"imu_from_job": )" + std::to_string(first["virtual-1"]) + "}}}");
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t later = r.j()["id"];
  EXPECT_EQ(r.j()["items"], json::parse(R"(["appearance","velocity","position","attitude","outage_hold"])"));
  const json later_deviations = r.j()["deviations"];  // a local: a range over a temporary's member dangles
  for (const auto& d : later_deviations) EXPECT_EQ(d.get<std::string>().rfind("simulator:", 0), std::string::npos) << d;
  json job;
  const auto later_deadline = std::chrono::steady_clock::now() + std::chrono::minutes(10);
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    job = lims.get("/api/v1/jobs/" + std::to_string(later));
    if (job["state"] == "awaiting_operator") lims.answer_prompts(later);
  } while (!finished(job["state"]) && std::chrono::steady_clock::now() < later_deadline);
  ASSERT_EQ(job["state"], "done") << job.dump(2) << srv.diagnostics();
  const json results = lims.get("/api/v1/jobs/" + std::to_string(later) + "/results")["results"];
  std::map<std::string, int> per_item;
  for (const auto& x : results) ++per_item[x["item"]];
  EXPECT_EQ(per_item.size(), 5u) << results.dump(1);
  EXPECT_EQ(per_item.count("scale_factor"), 0u);
  EXPECT_NE(find(results, "position", "3d", "precision_m"), nullptr);
  EXPECT_EQ(srv.stop(), 0);
  fs::remove_all(dir);
}
