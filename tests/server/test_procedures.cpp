// The registered procedures: every item has one, each names the devices it
// drives, and a job is refused at creation when its station lacks a device one
// of its items needs (before, it failed when the item reached for the device,
// after every item before it had run).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "job_bench.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/procedures.hpp"
#include "navcal/server/jobs/refusal.hpp"

using namespace navcal;
using namespace navcal::server::jobs;
using nlohmann::json;

namespace {

JobRequest request(const std::string& body) { return parse_job_request(json::parse(body), {}); }

/// A station with only the table, its fixture and the terminal stream.
void table_only(Station& s) {
  s.make_simulator = {};
  s.make_terminal_control = {};
  std::erase_if(s.devices, [](const DeviceInfo& d) { return d.kind == "simulator"; });
}

}  // namespace

TEST(Procedures, EveryItemHasOneThatNamesItsDevices) {
  const JobRequest first = request(R"({"station": "s", "kind": "first"})");
  for (const Item item : known_items()) {
    const Procedure& p = procedure_of(item);
    EXPECT_EQ(p.item, item);
    const auto needs = p.needs(first);
    if (item == Item::Appearance) {
      EXPECT_TRUE(needs.empty()) << "a person answers the checklist";
      EXPECT_EQ(p.planned_s(first), 0.0);
    } else if (item == Item::Attitude) {
      EXPECT_TRUE(needs.empty()) << "a first calibration's position runs give the attitude";
      EXPECT_EQ(p.planned_s(first), 0.0);
    } else if (is_simulator_item(item)) {
      EXPECT_EQ(needs, (std::vector<Device>{Device::Simulator, Device::TerminalControl, Device::TerminalStream}))
          << to_string(item);
      EXPECT_GT(p.planned_s(first), 0.0) << to_string(item);
    } else if (item == Item::Misalignment) {
      EXPECT_TRUE(needs.empty()) << "a first calibration's scale-factor steps give the misalignment";
    } else {
      EXPECT_EQ(needs, (std::vector<Device>{Device::Turntable, Device::TerminalStream})) << to_string(item);
      EXPECT_GT(p.planned_s(first), 0.0) << to_string(item);
    }
  }
  // The road method drives nothing here: its two logs are uploaded.
  const JobRequest road = request(
      R"({"station": "s", "items": ["position"], "params": {"position": {"method": "road"}}})");
  EXPECT_TRUE(procedure_of(Item::Position).needs(road).empty());
  EXPECT_EQ(procedure_of(Item::Position).planned_s(road), 0.0);
  // Attitude on its own has runs of its own, misalignment rate steps.
  EXPECT_EQ(procedure_of(Item::Attitude).needs(request(R"({"station": "s", "items": ["attitude"]})")).size(), 3u);
  EXPECT_FALSE(procedure_of(Item::Misalignment).needs(request(R"({"station": "s", "items": ["misalignment"]})")).empty());
}

TEST(Procedures, AStationWithoutASimulatorIsRefusedTheSimulatorItemsAtCreation) {
  jobtest::JobBench b(50.0, {}, 39.9, {}, table_only);
  Station station = *app::virtual_station_entry(*b.vs);
  table_only(station);

  const auto missing = missing_devices(station, request(R"({"station": "virtual-1", "kind": "first"})"));
  ASSERT_EQ(missing.size(), 3u) << "velocity, position (with attitude) and outage_hold";
  for (const auto& m : missing) {
    EXPECT_TRUE(is_simulator_item(m.item)) << to_string(m.item);
    EXPECT_EQ(m.devices, (std::vector<Device>{Device::Simulator, Device::TerminalControl})) << to_string(m.item);
  }
  EXPECT_TRUE(missing_devices(station, request(R"({"station": "virtual-1", "items": ["bias", "scale_factor"]})")).empty());
  Station no_fixture = station;
  no_fixture.fixture = {};  // the operator re-mounts the terminal when asked
  EXPECT_TRUE(missing_devices(no_fixture, request(R"({"station": "virtual-1", "items": ["bias", "accel"]})")).empty());
  Station no_table = station;
  no_table.make_turntable = {};
  const auto untabled = missing_devices(no_table, request(R"({"station": "virtual-1", "items": ["appearance", "bias"]})"));
  ASSERT_EQ(untabled.size(), 1u);
  EXPECT_EQ(untabled[0].item, Item::Bias);
  EXPECT_EQ(untabled[0].devices, std::vector<Device>{Device::Turntable});
  EXPECT_TRUE(missing_devices(station, request(R"({"station": "virtual-1", "items": ["position", "attitude"],
      "params": {"position": {"method": "road"}, "attitude": {"method": "road"}}})")).empty());

  try {
    b.service->create(json{{"station", "virtual-1"}, {"kind", "first"}}, "tester");
    ADD_FAILURE() << "a first calibration was accepted on a station without a simulator";
  } catch (const Refusal& r) {
    EXPECT_EQ(r.kind(), RefusalKind::Invalid);
    EXPECT_EQ(r.field(), "/items");
    const std::string detail = r.what();
    EXPECT_NE(detail.find("velocity (no simulator, no terminal control link)"), std::string::npos) << detail;
    EXPECT_NE(detail.find("outage_hold"), std::string::npos) << detail;
    EXPECT_EQ(detail.find("bias_stability"), std::string::npos) << "the table items can run: " << detail;
    EXPECT_NE(detail.find("its devices: turntable"), std::string::npos) << detail;
  }
  const json listed = b.service->list(10, "");
  EXPECT_TRUE(listed["jobs"].empty()) << "nothing was queued";
  // What the station can run is accepted.
  const json ok = b.service->create(json{{"station", "virtual-1"}, {"items", {"bias"}}}, "tester");
  EXPECT_TRUE(ok["state"] == "queued" || ok["state"] == "running") << ok;
  b.service->cancel(ok["id"], "tester");
}
