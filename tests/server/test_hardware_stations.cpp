// Hardware stations from a `navcal serve --stations FILE` file: every field
// checked with the JSON pointer of what is wrong, and a station read from a
// file running a job through the same drivers (here pointed at the in-process
// virtual station's devices, which speak the hardware protocols), its re-mount
// put to the operator as a prompt, its environment read from its transmitter.
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <chrono>
#include <string>
#include <thread>

#include "navcal/app/stations.hpp"
#include "navcal/db/repositories.hpp"

using namespace navcal;
using nlohmann::json;

namespace {

std::string refusal(const std::string& text) {
  try {
    app::hardware_stations_from_json(text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<accepted>";
}

const char* kMinimal = R"({"stations": [{"id": "bench-1", "latitude_deg": 39.9, "height_m": 50,
                                          "terminal": {"link": "tcp", "host": "10.0.0.5", "port": 4001}}]})";

}  // namespace

TEST(HardwareStations, FileFieldsAreCheckedByName) {
  const auto ok = app::hardware_stations_from_json(kMinimal);
  ASSERT_EQ(ok.size(), 1u);
  EXPECT_EQ(ok[0]->id, "bench-1");
  EXPECT_EQ(ok[0]->kind, "hardware");
  EXPECT_EQ(ok[0]->fixture, nullptr) << "a hardware station re-mounts through the operator";
  EXPECT_FALSE(ok[0]->make_turntable) << "no turntable given";
  EXPECT_TRUE(ok[0]->make_terminal);
  EXPECT_NEAR(ok[0]->inner_rate_limit_radps, core::dps_to_radps(400), 1e-12);

  EXPECT_EQ(refusal("{"), "not JSON (check the brackets and commas)");
  EXPECT_EQ(refusal(R"({"stations": []})").rfind("/stations:", 0), 0u);
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a b", "latitude_deg": 0, "height_m": 0, "terminal": {"link": "tcp", "host": "h", "port": 1}}]})")
                .rfind("/stations/0/id:", 0), 0u);
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a", "latitude_deg": 95, "height_m": 0}]})").rfind("/stations/0/latitude_deg:", 0), 0u);
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a", "latitude_deg": 0, "height_m": 0}]})").rfind("/stations/0/terminal:", 0), 0u);
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a", "latitude_deg": 0, "height_m": 0, "terminal": {"link": "serial", "device": "/dev/ttyS0", "baud": 12345}}]})")
                .rfind("/stations/0/terminal/baud:", 0), 0u);
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a", "latitude_deg": 0, "height_m": 0, "terminal": {"link": "usb"}}]})")
                .rfind("/stations/0/terminal/link:", 0), 0u);
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a", "latitude_deg": 0, "height_m": 0, "terminal": {"link": "tcp", "host": "h", "port": 1},
                                      "simulator": {"host": "s"}}]})").rfind("/stations/0/simulator:", 0), 0u)
      << "a simulator needs the control link";
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a", "latitude_deg": 0, "height_m": 0, "terminal": {"link": "tcp", "host": "h", "port": 1},
                                      "turntable": {"host": "t", "speed": 3}}]})").rfind("/stations/0/turntable/speed:", 0), 0u);
  EXPECT_EQ(refusal(R"({"stations": [{"id": "a", "latitude_deg": 0, "height_m": 0, "terminal": {"link": "tcp", "host": "h", "port": 1},
                                      "environment": {"host": "e", "registers": "coils"}}]})").rfind("/stations/0/environment/registers:", 0), 0u);
  const std::string twice = std::string(R"({"stations": [)") + json::parse(kMinimal)["stations"][0].dump() + "," +
                            json::parse(kMinimal)["stations"][0].dump() + "]}";
  EXPECT_EQ(refusal(twice).rfind("/stations/1/id:", 0), 0u);
}

TEST(HardwareStations, AStationFromAFileRunsAJobAndPromptsTheMount) {
#ifdef __OPTIMIZE__
  jobtest::JobBench b(50.0, {});
#else
  jobtest::JobBench b(10.0, {});
#endif
  const auto split = [](const std::string& ep) { return json{{"host", ep.substr(0, ep.rfind(':'))}, {"port", std::stoi(ep.substr(ep.rfind(':') + 1))}}; };
  json t = split(b.vs->terminal_endpoint());
  t["link"] = "tcp";
  json tt = split(b.vs->turntable_endpoint());
  tt["response_timeout_ms"] = 300;
  const json file = {{"stations", {{{"id", "bench-1"},
                                    {"name", "Bench 1"},
                                    {"latitude_deg", 39.9},
                                    {"longitude_deg", 116.4},
                                    {"height_m", 50},
                                    {"measured_g_mps2", 9.8015},
                                    {"turntable", tt},
                                    {"terminal", t},
                                    {"environment", split(b.vs->environment_endpoint())}}}}};
  auto stations = app::hardware_stations_from_json(file.dump());
  ASSERT_EQ(stations.size(), 1u);
  // Nothing paces a hardware station's devices: these virtual ones stand in
  // for hardware, so they run at their speed throughout (the engine idles a
  // virtual station at real time only through its own entry).
  b.vs->set_in_use(true);
  ASSERT_TRUE(stations[0]->measured_g_mps2.has_value());
  b.service->add_station(stations[0]);
  const json listed = b.service->station("bench-1");
  EXPECT_EQ(listed["kind"], "hardware");
  EXPECT_EQ(listed["devices"].size(), 3u) << listed.dump();

  const std::int64_t id = b.service->create(json::parse(R"({"station": "bench-1", "items": ["bias"],
      "params": {"bias": {"dwell_s": 2, "settle_s": 0}}})"), "tester")["id"];
  json prompts;
  for (int i = 0; i < 1500; ++i) {
    prompts = b.service->prompts(id)["prompts"];
    if (!prompts.empty()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(prompts.size(), 1u) << b.service->get(id).dump(2);
  EXPECT_EQ(prompts[0]["choices"], json({"mounted"}));
  EXPECT_NE(prompts[0]["text"].get<std::string>().find("+Z axis up"), std::string::npos) << prompts[0].dump();
  EXPECT_EQ(b.service->get(id)["state"], "awaiting_operator");
  b.service->answer_prompt(id, prompts[0]["id"], "mounted", "", "alice");
  const json done = b.wait_finished(id, std::chrono::seconds(120));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  int bias_rows = 0;
  const json results = b.service->results(id)["results"];
  for (const auto& r : results) bias_rows += r["quantity"] == "bias_dph";
  EXPECT_GE(bias_rows, 2) << "the four-position bias of the two horizontal axes at least";
  EXPECT_EQ(db::SampleStore(b.db).read_events(id, "environment").size(), 1u) << "its transmitter was read";
}
