// The simulator items as jobs on the in-process virtual station: velocity,
// position with attitude on the same runs, and the hold after a GNSS outage.
// The terminal is switched to the simulator's IMU and back; the truth and the
// terminal's solutions are stored as streams; the results come from them, and
// the exported CSV streams give the same figures through the offline reader.
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <chrono>
#include <optional>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <tuple>

#include "navcal/core/frames.hpp"
#include "navcal/core/record_compare.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/formats/record_reader.hpp"
#include "navcal/drivers/terminal_control.hpp"
#include "navcal/server/jobs/refusal.hpp"

using namespace navcal;
using nlohmann::json;

namespace {

#ifdef __OPTIMIZE__
constexpr double kSpeed = 100.0;
#else
constexpr double kSpeed = 20.0;  // the unoptimised filter and synthesiser
#endif

const json* find(const json& results, const std::string& item, const std::string& axis, const std::string& q, int run) {
  for (const auto& r : results)
    if (r["item"] == item && r["axis"] == axis && r["quantity"] == q && r.value("run", 0) == run) return &r;
  return nullptr;
}

}  // namespace

TEST(SimulatorItems, VelocityPositionAttitudeAndOutageFromTheStoredStreams) {
  jobtest::JobBench b(kSpeed, {});
  const json created = b.service->create(json::parse(R"({"station": "virtual-1",
      "items": ["velocity", "position", "attitude", "outage_hold"],
      "params": {"velocity": {"runs": 2, "wait_s": 60, "record_s": 60, "output_rate_hz": 20},
                 "position": {"runs": 2, "wait_s": 60, "record_s": 60},
                 "outage_hold": {"aided_s": 120, "after_s": [10, 30]}}})"),
                                         "tester");
  const std::int64_t id = created["id"];
  bool says_error_free = false;
  for (const auto& d : created["deviations"]) says_error_free = says_error_free || d.get<std::string>().starts_with("simulator:");
  EXPECT_TRUE(says_error_free) << created["deviations"].dump();
  const json done = b.wait_finished(id, std::chrono::seconds(600));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  const json results = b.service->results(id)["results"];

  for (int run = 1; run <= 2; ++run) {
    const json* v = find(results, "velocity", "3d", "deviation_mps", run);
    ASSERT_NE(v, nullptr) << results.dump(1);
    EXPECT_GT((*v)["value"].get<double>(), 0.0);
    EXPECT_LT((*v)["value"].get<double>(), 0.5) << "aided velocity against DGNSS fixes of 0.05 m/s";
    EXPECT_GT((*v)["U"].get<double>(), 0.0);
    const json* p = find(results, "position", "3d", "deviation_m", run);
    ASSERT_NE(p, nullptr);
    EXPECT_LT((*p)["value"].get<double>(), 4.0) << "DGNSS: H 0.5 m, V 0.8 m per axis";
    EXPECT_NE(find(results, "position", "h", "horizontal_rms_m", run), nullptr);
    EXPECT_NE(find(results, "position", "v", "vertical_rms_m", run), nullptr);
    const json* a = find(results, "attitude", "3d", "deviation_deg", run);
    ASSERT_NE(a, nullptr) << "attitude from the position runs";
    EXPECT_LT((*a)["value"].get<double>(), 2.0);
    for (const char* ax : {"heading", "pitch", "roll"}) EXPECT_NE(find(results, "attitude", ax, "rms_deg", run), nullptr) << ax;
  }
  EXPECT_NE(find(results, "velocity", "3d", "precision_mps", 0), nullptr);
  EXPECT_NE(find(results, "position", "3d", "precision_m", 0), nullptr);
  EXPECT_NE(find(results, "attitude", "3d", "precision_deg", 0), nullptr);
  int holds = 0;
  for (const auto& r : results)
    if (r["item"] == "outage_hold") {
      ++holds;
      EXPECT_TRUE(r["after_s"] == 10 || r["after_s"] == 30) << r.dump();
      EXPECT_LT(r["value"].get<double>(), 20.0) << r.dump();
    }
  EXPECT_EQ(holds, 6) << "3-D, horizontal and vertical at 10 s and 30 s";

  // The record: the runs as steps, the streams as stored.
  const auto steps = db::StepRepository(b.db).for_job(id);
  std::map<std::string, int> runs;
  for (const auto& s : steps) {
    EXPECT_EQ(s.kind, "simulator_run");
    ++runs[s.item];
  }
  EXPECT_EQ(runs["velocity"], 2);
  EXPECT_EQ(runs["position"], 2);
  EXPECT_EQ(runs["attitude"], 0) << "attitude shares the position runs";
  EXPECT_EQ(runs["outage_hold"], 1);
  const db::SampleStore store(b.db);
  const double scenario_s = 2 * 122 + 2 * 122 + (120 + 30 + 5);
  EXPECT_GE(store.count(id, "simulator.truth"), static_cast<std::int64_t>(scenario_s * 200 * 0.99));
  EXPECT_GT(store.count(id, "terminal.nav"), 1000);

  // The fixes fed to the terminal: DGNSS at 10 Hz near the truth, none after the cut.
  const auto fixes = store.read_nav(id, "simulator.gnss", 0, std::numeric_limits<std::int64_t>::max());
  EXPECT_GE(fixes.size(), static_cast<std::size_t>((2 * 122 + 2 * 122 + 120) * 10 * 0.99));
  const auto cut_ns = json::parse(steps.back().params_json)["cut_ns"].get<std::int64_t>();
  ASSERT_EQ(steps.back().item, "outage_hold");
  const auto all_truth = store.read_nav(id, "simulator.truth", 0, std::numeric_limits<std::int64_t>::max());
  std::map<std::int64_t, const core::NavEpoch*> truth_at;
  for (const auto& t : all_truth) truth_at[t.t] = &t;
  for (const auto& f : fixes) {
    ASSERT_EQ(f.solution, core::NavSolution::Dgnss);
    ASSERT_GE(f.satellites, 4);
    EXPECT_FALSE(f.t > cut_ns + 100'000'000 && f.t <= steps.back().t_end_ns) << "a fix " << f.t - cut_ns << " ns after the cut";
    const auto t = truth_at.find(f.t);
    ASSERT_NE(t, truth_at.end()) << "each fix falls on a truth epoch";
    EXPECT_LT(std::abs(f.height_m - t->second->height_m), 8.0) << "DGNSS: σ_v 0.8 m";
  }
  bool listed = false;
  const json streams = b.service->streams(id)["streams"];
  for (const auto& s : streams)
    if (s["name"] == "simulator.gnss") listed = s["kind"] == "nav";
  EXPECT_TRUE(listed) << b.service->streams(id).dump();

  // The exported streams give the same first velocity run through the offline reader.
  const auto& s0 = steps.front();
  ASSERT_EQ(s0.item, "velocity");
  const auto read = [&](const std::string& name, std::int64_t from, std::int64_t to) {
    return drivers::formats::read_record(b.service->stream_csv(id, name, from, to)).nav;
  };
  const auto term = read("terminal.nav", s0.t_start_ns, s0.t_end_ns);
  const auto truth = read("simulator.truth", s0.t_start_ns - core::kNsPerSecond, s0.t_end_ns + core::kNsPerSecond);
  core::NavCompareOptions o;
  o.reference_uncertainty = app::virtual_station_entry(*b.vs)->simulator_truth_uncertainty;
  const auto offline = core::compare_run(term, truth, o);
  const json* v1 = find(results, "velocity", "3d", "deviation_mps", 1);
  EXPECT_EQ(offline.velocity.deviation_mps, (*v1)["value"].get<double>()) << "the service analyses the streams as exported";
  EXPECT_EQ((*v1)["run"], 1);

  // The terminal is back on its own IMU and raw output.
  drivers::TerminalControlConfig cc;
  const std::string sdk = b.vs->terminal_sdk_endpoint();
  cc.host = sdk.substr(0, sdk.rfind(':'));
  cc.port = std::stoi(sdk.substr(sdk.rfind(':') + 1));
  drivers::TerminalControl control(cc);
  control.connect();
  const auto st = control.status();
  EXPECT_EQ(st.imu, drivers::ImuSource::Internal);
  EXPECT_EQ(st.format, drivers::OutputFormat::Gtimu);
}

// The lever arm is a job parameter: the simulator makes its fixes at the
// antenna, the terminal (installed with the same arm) reports its IMU, and the
// deviation against the truth at the IMU stays at the RTK level.
TEST(SimulatorItems, TheAntennaLeverArmMovesTheFixesAndNotTheResult) {
  const Eigen::Vector3d arm(0.8, -0.4, 1.5);
  jobtest::JobBench b(kSpeed, {}, 39.9, {}, {}, [&](drivers::emulators::VirtualStationConfig& vc) {
    vc.terminal.nav.lever_arm_b_m = arm;
  });
  const json created = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["position"],
      "params": {"position": {"runs": 1, "wait_s": 60, "record_s": 60},
                 "simulator": {"grade": "rtk", "lever_arm_b_m": [0.8, -0.4, 1.5]}}})"),
                                         "tester");
  const std::int64_t id = created["id"];
  EXPECT_EQ(created["params"]["simulator"]["lever_arm_b_m"], json::parse("[0.8, -0.4, 1.5]"));
  const json done = b.wait_finished(id, std::chrono::seconds(600));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  const db::SampleStore store(b.db);
  const auto steps = db::StepRepository(b.db).for_job(id);
  ASSERT_EQ(steps.size(), 1u);
  EXPECT_EQ(json::parse(steps[0].params_json)["lever_arm_b_m"], json::parse("[0.8, -0.4, 1.5]"));
  const auto all = std::numeric_limits<std::int64_t>::max();
  const auto fixes = store.read_nav(id, "simulator.gnss", 0, all);
  std::map<std::int64_t, core::NavEpoch> truth;
  for (const auto& t : store.read_nav(id, "simulator.truth", 0, all)) truth[t.t] = t;
  double sum = 0;
  std::size_t n = 0;
  for (const auto& f : fixes) {
    const auto t = truth.find(f.t);
    ASSERT_NE(t, truth.end());
    const auto radii = core::radii_of_curvature(t->second.lat_rad);
    const Eigen::Vector3d d((f.lon_rad - t->second.lon_rad) * (radii.prime_vertical_m + t->second.height_m) * std::cos(t->second.lat_rad),
                            (f.lat_rad - t->second.lat_rad) * (radii.meridian_m + t->second.height_m), f.height_m - t->second.height_m);
    sum += d.norm();
    ++n;
  }
  ASSERT_GT(n, 1000u);
  EXPECT_NEAR(sum / static_cast<double>(n), arm.norm(), 0.1) << "the fixes are at the antenna, " << arm.norm() << " m from the IMU";
  const json results = b.service->results(id)["results"];
  const json* p = find(results, "position", "3d", "deviation_m", 1);
  ASSERT_NE(p, nullptr) << results.dump(2);
  EXPECT_LT((*p)["value"].get<double>(), 0.5) << "RTK with the arm compensated; unmatched it would be ≈ " << arm.norm() << " m";
}

TEST(SimulatorItems, RequestsAreCheckedBeforeTheyQueue) {
  jobtest::JobBench b(kSpeed, {});
  const auto status_of = [&](const char* body) {
    try {
      b.service->create(json::parse(body), "tester");
    } catch (const server::jobs::Refusal& e) {
      return std::make_tuple(std::optional<server::jobs::RefusalKind>(e.kind()), e.field());
    }
    return std::make_tuple(std::optional<server::jobs::RefusalKind>(), std::string());
  };
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["velocity"], "params": {"simulator": {"imu_from_job": 999}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/simulator/imu_from_job")));
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["velocity"], "params": {"simulator": {"grade": "ppp"}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/simulator/grade")));
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["velocity"], "params": {"velocity": {"output_rate_hz": 500}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/velocity/output_rate_hz")));
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["position", "attitude"], "params": {"attitude": {"runs": 2}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/attitude")));
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["position"], "params": {"simulator": {"lever_arm_b_m": [0, 0, 80]}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/simulator/lever_arm_b_m/2")));
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["position"], "params": {"simulator": {"lever_arm_b_m": [0, 1]}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/simulator/lever_arm_b_m")));
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["bias"], "params": {"simulator": {}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/simulator")));
  EXPECT_EQ(status_of(R"({"station": "virtual-1", "items": ["outage_hold"], "params": {"outage_hold": {"after_s": [600, 60]}}})"),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/params/outage_hold/after_s/1")));
}
