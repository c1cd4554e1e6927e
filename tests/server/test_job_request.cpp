#include <gtest/gtest.h>

#include "navcal/server/jobs/refusal.hpp"
#include "navcal/server/jobs/job_request.hpp"

using navcal::server::jobs::Refusal;
using namespace navcal::server::jobs;
using nlohmann::json;

namespace {
// The field a refusal names, so each test checks that the right field is blamed.
std::string refused_field(const json& body) {
  try {
    parse_job_request(body, {});
  } catch (const Refusal& e) {
    EXPECT_EQ(e.kind(), RefusalKind::Invalid);
    return e.field();
  }
  ADD_FAILURE() << "accepted: " << body.dump();
  return "<accepted>";
}
}  // namespace

// Guards the defaults a bare request gets: they are what the record says was run.
TEST(JobRequest, DefaultsFilledIn) {
  auto r = parse_job_request(json{{"station", "virtual-1"}, {"items", {"scale_factor"}}}, {});
  EXPECT_EQ(r.station, "virtual-1");
  EXPECT_EQ(r.scale_factor.rates_dps, (std::vector<double>{5, 10, 20, 50, 100, 200}));
  EXPECT_EQ(r.scale_factor.orientations, (std::vector<std::string>{"+x", "+y", "+z"}));
  const json n = r.to_json();
  EXPECT_EQ(n["params"]["scale_factor"]["rates_dps"].size(), 6u);
  EXPECT_EQ(n["items"], json({"scale_factor"}));
}

TEST(JobRequest, IssueExampleAccepted) {
  auto r = parse_job_request(json::parse(R"({"station": "virtual-1", "items": ["scale_factor"],
      "params": {"scale_factor": {"rates_dps": [5, 10, 20, 50, 100, 200]}}})"), {});
  EXPECT_EQ(r.scale_factor.rates_dps.size(), 6u);
}

// Guards that every kind of bad input names the offending field as a JSON pointer.
TEST(JobRequest, RefusalsNameTheField) {
  EXPECT_EQ(refused_field(json::array()), "");
  EXPECT_EQ(refused_field(json{{"items", {"scale_factor"}}}), "/station");
  EXPECT_EQ(refused_field(json{{"station", 3}, {"items", {"scale_factor"}}}), "/station");
  EXPECT_EQ(refused_field(json{{"station", "s"}}), "/items");
  EXPECT_EQ(refused_field(json{{"station", "s"}, {"items", json::array()}}), "/items");
  EXPECT_EQ(refused_field(json{{"station", "s"}, {"items", {"scale_factor", "warp_drive"}}}), "/items/1");
  EXPECT_EQ(refused_field(json{{"station", "s"}, {"kind", "second"}}), "/kind");
  EXPECT_EQ(refused_field(json{{"station", "s"}, {"kind", "subsequent"}, {"items", {"velocity", "bias"}}}), "/items/1");
  EXPECT_EQ(refused_field(json{{"station", "s"}, {"items", {"scale_factor", "scale_factor"}}}), "/items/1");
  EXPECT_EQ(refused_field(json{{"station", "s"}, {"items", {"scale_factor"}}, {"colour", "red"}}), "/colour");
  EXPECT_EQ(refused_field(json{{"station", "s"}, {"items", {"scale_factor"}}, {"params", {{"bias", json::object()}}}}), "/params/bias");
  auto with_sf = [](json sf) { return json{{"station", "s"}, {"items", {"scale_factor"}}, {"params", {{"scale_factor", sf}}}}; };
  EXPECT_EQ(refused_field(with_sf({{"rates_dps", "fast"}})), "/params/scale_factor/rates_dps");
  EXPECT_EQ(refused_field(with_sf({{"rates_dps", {10}}})), "/params/scale_factor/rates_dps");
  EXPECT_EQ(refused_field(with_sf({{"rates_dps", {5, 10, 20, 500}}})), "/params/scale_factor/rates_dps/3");
  EXPECT_EQ(refused_field(with_sf({{"rates_dps", {5, -10}}})), "/params/scale_factor/rates_dps/1");
  EXPECT_EQ(refused_field(with_sf({{"rates_dps", {5, "10"}}})), "/params/scale_factor/rates_dps/1");
  EXPECT_EQ(refused_field(with_sf({{"rates_dps", {5, 5}}})), "/params/scale_factor/rates_dps/1");
  EXPECT_EQ(refused_field(with_sf({{"orientations", {"+x", "up"}}})), "/params/scale_factor/orientations/1");
  EXPECT_EQ(refused_field(with_sf({{"settle_s", -1}})), "/params/scale_factor/settle_s");
  EXPECT_EQ(refused_field(with_sf({{"rate", 5}})), "/params/scale_factor/rate");
}

// Guards the rate limit: it comes from the station, not a constant.
TEST(JobRequest, RateLimitFromStation) {
  json body = {{"station", "s"}, {"items", {"scale_factor"}}, {"params", {{"scale_factor", {{"rates_dps", {10, 150}}}}}}};
  EXPECT_NO_THROW(parse_job_request(body, {400}));
  try {
    parse_job_request(body, {100});
    FAIL();
  } catch (const Refusal& e) {
    EXPECT_EQ(e.field(), "/params/scale_factor/rates_dps/1");
    EXPECT_NE(std::string(e.what()).find("100"), std::string::npos) << e.what();
  }
}

// Guards whole-turn recording: the window is a whole number of turns ≥ the minimum.
TEST(JobRequest, TurnsForWholeTurns) {
  EXPECT_EQ(turns_for(5, 10), 1);     // one turn = 72 s
  EXPECT_EQ(turns_for(36, 10), 1);    // exactly 10 s
  EXPECT_EQ(turns_for(50, 10), 2);    // 7.2 s per turn
  EXPECT_EQ(turns_for(200, 10), 6);   // 1.8 s per turn → 10.8 s
  EXPECT_EQ(turns_for(-200, 10), 6);
}

// Item ids are an enum at the engine; the wire ids round-trip and unknown ones are refused.
TEST(JobRequest, ItemIdsRoundTrip) {
  for (auto item : known_items()) EXPECT_EQ(item_from(to_string(item)), item);
  EXPECT_EQ(known_items().size(), 10u);
  EXPECT_EQ(to_string(Item::OutageHold), "outage_hold");
  EXPECT_FALSE(item_from("Scale_Factor"));
  EXPECT_FALSE(item_from(""));
}

// Priority: 0…9, default 0, stored in the normalised request.
TEST(JobRequest, PriorityIsAWholeNumberZeroToNine) {
  const json base = {{"station", "s"}, {"items", {"scale_factor"}}};
  EXPECT_EQ(parse_job_request(base, {}).priority, 0);
  json p = base;
  p["priority"] = 7;
  const auto r = parse_job_request(p, {});
  EXPECT_EQ(r.priority, 7);
  EXPECT_EQ(r.to_json()["priority"], 7);
  EXPECT_TRUE(r.has(Item::ScaleFactor));
  EXPECT_FALSE(r.has(Item::Bias));
  for (const json& bad : {json(10), json(-1), json(2.5), json("high"), json(nullptr)}) {
    p["priority"] = bad;
    EXPECT_EQ(refused_field(p), "/priority") << bad;
  }
}

// The kinds of §7.1: without items a job has every item of its kind; with
// items each must belong to it; the kind is kept on the stored request.
TEST(JobRequest, CalibrationKindsGiveTheItemsOfTheSpecification) {
  const auto first = parse_job_request(json{{"station", "s"}, {"kind", "first"}}, {});
  EXPECT_EQ(first.items.size(), 10u);
  EXPECT_EQ(first.to_json()["kind"], "first");
  const auto later = parse_job_request(json{{"station", "s"}, {"kind", "subsequent"}}, {});
  EXPECT_EQ(later.items, (std::vector<Item>{Item::Appearance, Item::Velocity, Item::Position, Item::Attitude, Item::OutageHold}));
  EXPECT_FALSE(has_table_item(later));
  const auto in_use = parse_job_request(json{{"station", "s"}, {"kind", "in_use"}, {"items", {"position"}}}, {});
  EXPECT_EQ(in_use.items, (std::vector<Item>{Item::Position}));
  const auto back = stored_job_request(later.to_json().dump(), {});
  EXPECT_EQ(back.kind, CalibrationKind::Subsequent);
  EXPECT_EQ(back.items, later.items);
  EXPECT_FALSE(parse_job_request(json{{"station", "s"}, {"items", {"bias"}}}, {}).to_json().contains("kind"));
  // The station runs the table items before the simulator items, whatever the request's order.
  const auto mixed = parse_job_request(json{{"station", "s"}, {"items", {"velocity", "bias", "appearance"}}}, {});
  EXPECT_EQ(run_order(mixed), (std::vector<Item>{Item::Appearance, Item::Bias, Item::Velocity}));
}

// The simulator items' defaults are the specification's; shortening is a deviation.
TEST(JobRequest, SimulatorDefaultsAndDeviations) {
  const auto r = parse_job_request(json{{"station", "s"}, {"items", {"velocity", "position", "attitude", "outage_hold", "bias"}}}, {});
  EXPECT_EQ(r.velocity.runs, 3);
  EXPECT_EQ(r.velocity.record_s, 900);
  EXPECT_EQ(r.velocity.output_rate_hz, 200);
  EXPECT_EQ(r.position.record_s, 3600);
  EXPECT_EQ(r.outage_hold.after_s, (std::vector<double>{60, 600, 3600}));
  EXPECT_TRUE(attitude_shares_position_runs(r));
  EXPECT_FALSE(r.to_json()["params"].contains("attitude")) << "attitude's runs are position's";
  for (const auto& d : r.deviations()) EXPECT_EQ(d.rfind("bias:", 0), std::string::npos) << d;
  EXPECT_TRUE(r.deviations().empty()) << json(r.deviations()).dump();
  const auto short_runs = parse_job_request(json::parse(R"({"station": "s", "items": ["velocity"],
      "params": {"velocity": {"runs": 2, "record_s": 60}}})"), {});
  const auto d = short_runs.deviations();
  ASSERT_EQ(d.size(), 3u) << json(d).dump();  // fewer runs, shorter record, and no table results for the IMU
}

// The road method: position and attitude by "method": "road", the road
// settings only with a road item, no simulator runs for a road item, and the
// stored request reads back the same.
TEST(JobRequest, RoadMethodParameters) {
  const auto both = parse_job_request(json::parse(R"({"station": "s", "items": ["position", "attitude", "velocity"],
      "params": {"position": {"method": "road"}, "attitude": {"method": "road"},
                 "road": {"lever_arm_body_m": [1.2, -0.3, 0.8], "u_position_m": [0.05, 0.05, 0.1]}}})"), {});
  EXPECT_TRUE(is_road(both, Item::Position));
  EXPECT_TRUE(is_road(both, Item::Attitude));
  EXPECT_FALSE(is_road(both, Item::Velocity));
  EXPECT_TRUE(has_road_item(both));
  EXPECT_TRUE(has_simulator_run(both)) << "velocity runs on the simulator";
  EXPECT_FALSE(attitude_shares_position_runs(both)) << "shared runs are simulator runs";
  EXPECT_EQ(both.road.lever_arm_body_m, (std::array<double, 3>{1.2, -0.3, 0.8}));
  EXPECT_EQ(both.road.u_position_m[2], 0.1);
  EXPECT_EQ(both.road.u_time_tag_s, 0.001) << "the default";
  const json n = both.to_json();
  EXPECT_EQ(n["params"]["position"], json({{"method", "road"}}));
  EXPECT_EQ(n["params"]["attitude"], json({{"method", "road"}}));
  EXPECT_FALSE(n["params"]["velocity"].contains("method"));
  const auto back = stored_job_request(n.dump(), {});
  EXPECT_EQ(back.to_json(), n);

  // Position on the road, attitude on the simulator: attitude has runs of its own.
  const auto mixed = parse_job_request(json::parse(R"({"station": "s", "items": ["position", "attitude"],
      "params": {"position": {"method": "road"}, "attitude": {"runs": 2}}})"), {});
  EXPECT_FALSE(attitude_shares_position_runs(mixed));
  EXPECT_TRUE(runs_on_simulator(mixed, Item::Attitude));
  EXPECT_EQ(mixed.attitude.runs, 2);
  EXPECT_TRUE(mixed.to_json()["params"].contains("simulator"));

  EXPECT_EQ(refused_field(json::parse(R"({"station": "s", "items": ["position"], "params": {"position": {"method": "car"}}})")),
            "/params/position/method");
  EXPECT_EQ(refused_field(json::parse(R"({"station": "s", "items": ["velocity"], "params": {"velocity": {"method": "road"}}})")),
            "/params/velocity/method");
  EXPECT_EQ(refused_field(json::parse(R"({"station": "s", "items": ["position"], "params": {"road": {}}})")), "/params/road");
  EXPECT_EQ(refused_field(json::parse(R"({"station": "s", "items": ["position"],
      "params": {"position": {"method": "road", "runs": 2}}})")), "/params/position/runs");
  EXPECT_EQ(refused_field(json::parse(R"({"station": "s", "items": ["position"],
      "params": {"position": {"method": "road"}, "road": {"lever_arm_enu_m": [0, 0]}}})")), "/params/road/lever_arm_enu_m");
  EXPECT_EQ(refused_field(json::parse(R"({"station": "s", "items": ["position"],
      "params": {"position": {"method": "road"}, "road": {"u_position_m": [0.1, -1, 0.1]}}})")), "/params/road/u_position_m/1");
  EXPECT_EQ(refused_field(json::parse(R"({"station": "s", "items": ["position"],
      "params": {"position": {"method": "road"}, "simulator": {"grade": "rtk"}}})")), "/params/simulator");
  // A road job loads no IMU model, so its error-free IMU is no deviation.
  const auto road_only = parse_job_request(json::parse(R"({"station": "s", "items": ["position"],
      "params": {"position": {"method": "road"}}})"), {});
  EXPECT_TRUE(road_only.deviations().empty()) << json(road_only.deviations()).dump();
}
