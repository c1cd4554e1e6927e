// The environment of a calibration (SPEC §6.1: (20 ± 3) °C, 30 %–85 % RH): read
// from the station's Modbus TCP transmitter before each item, step and
// simulator run, and once a minute of device time while a step records, and
// recorded on the `environment` stream; outside the limits the job holds in
// awaiting_operator and continues once the air is back within them, and the
// hold is a deviation of the job. A failed sensor is a deviation, not a failed
// calibration; a station without a sensor takes readings entered by a person.
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <chrono>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "navcal/db/repositories.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/emulators/environment_emulator.hpp"
#include "navcal/drivers/modbus_environment_sensor.hpp"
#include "navcal/server/jobs/refusal.hpp"

using namespace navcal;
using nlohmann::json;

namespace {

#ifdef __OPTIMIZE__
constexpr double kSpeed = 50.0;
#else
constexpr double kSpeed = 10.0;
#endif

const char* kBiasJob = R"({"station": "virtual-1", "items": ["bias"], "params": {"bias": {"dwell_s": 2, "settle_s": 0}}})";

json wait_state(jobtest::JobBench& b, std::int64_t id, const std::string& state, std::chrono::seconds limit = std::chrono::seconds(60)) {
  const auto until = std::chrono::steady_clock::now() + limit;
  json j;
  while (std::chrono::steady_clock::now() < until) {
    j = b.service->get(id);
    if (j["state"] == state) return j;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << "job " << id << " did not reach " << state << ": " << j.dump(2);
  return j;
}

std::vector<json> environment_events(jobtest::JobBench& b, std::int64_t id) {
  std::vector<json> out;
  for (const auto& e : db::SampleStore(b.db).read_events(id, "environment")) out.push_back(json::parse(e.json));
  return out;
}

bool has_deviation(const json& job, const std::string& start) {
  for (const auto& d : job["deviations"])
    if (d.get<std::string>().starts_with(start)) return true;
  return false;
}

}  // namespace

// The driver against the emulator: both register kinds, the scales, a stalled
// transmitter named with its fault, and a reading no transmitter gives.
TEST(EnvironmentSensor, ModbusTransmitterReadings) {
  drivers::emulators::EnvironmentEmulator emu({});
  emu.start();
  emu.set(21.34, 47.26);
  drivers::ModbusEnvironmentSensorConfig c;
  c.port = emu.port();
  c.response_timeout_ms = 300;
  drivers::ModbusEnvironmentSensor s(c);
  auto r = s.read();
  EXPECT_NEAR(r.temperature_c, 21.3, 1e-9);
  EXPECT_NEAR(r.humidity_pct, 47.3, 1e-9);
  emu.set(-5.0, 12.0);  // a negative temperature is a signed register
  EXPECT_NEAR(s.read().temperature_c, -5.0, 1e-9);
  c.input_registers = false;
  drivers::ModbusEnvironmentSensor holding(c);
  EXPECT_NEAR(holding.read().humidity_pct, 12.0, 1e-9);
  emu.stall(true);
  try {
    s.read();
    ADD_FAILURE() << "a stalled transmitter answered";
  } catch (const drivers::DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("temperature"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("environment 127.0.0.1:"), std::string::npos) << e.what();
  }
  emu.stall(false);
  EXPECT_NEAR(s.read().temperature_c, -5.0, 1e-9) << "it reconnects after a failed read";
  c.temperature_scale_c = 1.0;  // a wrong scale gives an implausible reading
  emu.set(21.0, 40.0);
  drivers::ModbusEnvironmentSensor wrong(c);
  EXPECT_THROW(wrong.read(), drivers::DeviceError);
  c.port = 1;  // nothing listens there
  EXPECT_THROW(drivers::ModbusEnvironmentSensor{c}, drivers::DeviceError);
}

TEST(Environment, OutsideTheLimitsTheJobHoldsThenContinues) {
  jobtest::JobBench b(kSpeed, {});
  b.vs->environment().set(25.2, 50.0);
  const std::int64_t id = b.service->create(json::parse(kBiasJob), "tester")["id"];
  const json held = wait_state(b, id, "awaiting_operator");
  const std::string m = held["message"];
  EXPECT_NE(m.find("holding before bias"), std::string::npos) << m;
  EXPECT_NE(m.find("25.2 °C"), std::string::npos) << m;
  EXPECT_NE(m.find("§6.1"), std::string::npos) << m;
  EXPECT_EQ(db::SampleStore(b.db).count_imu(id, "terminal.imu"), 0) << "nothing is recorded while it holds";
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  b.vs->environment().set(20.4, 50.0);
  const json done = b.wait_finished(id, std::chrono::seconds(120));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_TRUE(has_deviation(done, "environment: held")) << done["deviations"].dump();
  const auto events = environment_events(b, id);
  int readings = 0, holds = 0;
  for (const auto& e : events) {
    readings += e["kind"] == "reading";
    if (e["kind"] == "hold") {
      ++holds;
      EXPECT_GE(e["held_s"].get<double>(), 1.0);
      EXPECT_LT(e["from_ns"].get<std::int64_t>(), e["to_ns"].get<std::int64_t>());
    }
  }
  EXPECT_EQ(holds, 1);
  EXPECT_GE(readings, 2) << "the reading that held it and the one that ended the hold";
  EXPECT_EQ(events.front()["source"].get<std::string>().rfind("environment 127.0.0.1:", 0), 0u) << events.front().dump();
  // The stream is part of the record and exports as t_ns,event.
  EXPECT_EQ(b.service->stream_csv(id, "environment", INT64_MIN, INT64_MAX).rfind("t_ns,event\n", 0), 0u);

  // Within the limits nothing holds and nothing is a deviation.
  const std::int64_t calm = b.service->create(json::parse(kBiasJob), "tester")["id"];
  const json ok = b.wait_finished(calm, std::chrono::seconds(120));
  ASSERT_EQ(ok["state"], "done");
  EXPECT_FALSE(has_deviation(ok, "environment")) << ok["deviations"].dump();
  EXPECT_EQ(environment_events(b, calm).size(), 1u);
}

// While a step records, the environment is read once a minute of device time.
// An excursion is on the record (an `excursion` event and a deviation naming
// the step); the step is not cut, and the job holds before the next step, not
// only before the next item. Before, a 1 h static record saw no reading at all.
TEST(Environment, AnExcursionDuringAStepIsRecordedAndHoldsBeforeTheNextStep) {
  jobtest::JobBench b(kSpeed, {});
  const std::int64_t id =
      b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias"], "params": {"bias": {"dwell_s": 150, "settle_s": 0}}})"),
                        "tester")["id"];
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (b.service->get(id)["message"].get<std::string>().find("recording the dwell at +z up, heading 0") == std::string::npos &&
         std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  b.vs->environment().set(25.2, 50.0);
  const json held = wait_state(b, id, "awaiting_operator", std::chrono::seconds(120));
  const std::string m = held["message"];
  EXPECT_NE(m.find("holding before bias at +z up, heading 90"), std::string::npos) << "before the next step: " << m;
  EXPECT_TRUE(has_deviation(held, "environment: 25.2 °C")) << held["deviations"].dump();
  const std::string d = held["deviations"].back();
  EXPECT_NE(d.find("during step 0 of the record"), std::string::npos) << held["deviations"].dump();
  b.vs->environment().set(20.4, 50.0);
  const json done = b.wait_finished(id, std::chrono::seconds(120));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_EQ(b.service->steps(id)["steps"].size(), 4u) << "the step the excursion fell in was kept whole";

  int excursions = 0, holds = 0, during = 0;
  for (const auto& e : environment_events(b, id)) {
    if (e["kind"] == "excursion") {
      ++excursions;
      EXPECT_EQ(e["step"], 0);
      EXPECT_NEAR(e["temperature_c"].get<double>(), 25.2, 0.01) << "as the transmitter gives it";
    }
    holds += e["kind"] == "hold";
    during += e.contains("during");
  }
  EXPECT_EQ(excursions, 1) << "one per step, however many readings saw it";
  EXPECT_EQ(holds, 1);
  EXPECT_GE(during, 1);
}

TEST(Environment, AFailedSensorIsADeviationNotAFailedCalibration) {
  jobtest::JobBench b(kSpeed, {});
  b.vs->environment().stall(true);
  const std::int64_t id = b.service->create(json::parse(kBiasJob), "tester")["id"];
  const json done = b.wait_finished(id, std::chrono::seconds(120));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_TRUE(has_deviation(done, "environment: the sensor failed")) << done["deviations"].dump();
  const auto events = environment_events(b, id);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.front()["kind"], "sensor_error");
}

TEST(Environment, AStationWithoutASensorTakesEnteredReadings) {
  jobtest::JobBench b(kSpeed, {}, 39.9, {}, [](server::jobs::Station& s) { s.make_environment_sensor = nullptr; });
  // Not entered at all: a deviation.
  const std::int64_t bare = b.service->create(json::parse(kBiasJob), "tester")["id"];
  const json plain = b.wait_finished(bare, std::chrono::seconds(120));
  ASSERT_EQ(plain["state"], "done");
  EXPECT_TRUE(has_deviation(plain, "environment: neither measured nor entered")) << plain["deviations"].dump();

  // Entered with the request, outside: it holds until a reading within is entered.
  json req = json::parse(kBiasJob);
  req["environment"] = {{"temperature_c", 16.0}, {"humidity_pct", 40}};
  const std::int64_t id = b.service->create(req, "tester")["id"];
  const json held = wait_state(b, id, "awaiting_operator");
  EXPECT_NE(held["message"].get<std::string>().find("/environment"), std::string::npos) << held["message"];
  const json entered = b.service->enter_environment(id, 19.5, 45, "alice");
  EXPECT_TRUE(entered["within"].get<bool>());
  const json done = b.wait_finished(id, std::chrono::seconds(120));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_TRUE(has_deviation(done, "environment: held")) << done["deviations"].dump();
  bool by_alice = false;
  for (const auto& e : environment_events(b, id)) by_alice = by_alice || (e["kind"] == "reading" && e["source"] == "entered by alice");
  EXPECT_TRUE(by_alice);
  try {
    b.service->enter_environment(id, 20, 50, "alice");
    ADD_FAILURE() << "a finished job took a reading";
  } catch (const server::jobs::Refusal& e) {
    EXPECT_EQ(e.kind(), server::jobs::RefusalKind::Conflict);
  }
}

// The runner paces a virtual station: at its speed while a job uses its
// devices (here: holding for the air, the sensor connected), at real time
// while it idles, and idle again on every way a job ends.
TEST(Environment, AVirtualStationRunsAtItsSpeedOnlyWhileAJobUsesIt) {
  std::mutex mu;
  std::vector<bool> calls;
  jobtest::JobBench b(kSpeed, {}, 39.9, {}, [&](server::jobs::Station& s) {
    s.devices_in_use = [&, pace = s.devices_in_use](bool in_use) {
      {
        const std::lock_guard<std::mutex> lk(mu);
        calls.push_back(in_use);
      }
      pace(in_use);
    };
  });
  EXPECT_EQ(b.vs->clock().speed(), 1.0) << "an idle station runs at real time";
  b.vs->environment().set(25.2, 50.0);
  const std::int64_t id = b.service->create(json::parse(kBiasJob), "tester")["id"];
  wait_state(b, id, "awaiting_operator");
  EXPECT_EQ(b.vs->clock().speed(), kSpeed) << "a job holding for the air uses the station";
  b.vs->environment().set(20.4, 50.0);
  const json done = b.wait_finished(id, std::chrono::seconds(120));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_EQ(b.vs->clock().speed(), 1.0) << "idle again once the job has released its devices";

  // A job cancelled while it holds leaves the station idle too.
  b.vs->environment().set(25.2, 50.0);
  const std::int64_t cancelled = b.service->create(json::parse(kBiasJob), "tester")["id"];
  wait_state(b, cancelled, "awaiting_operator");
  EXPECT_EQ(b.vs->clock().speed(), kSpeed);
  b.service->cancel(cancelled, "tester");
  const json c = b.wait_finished(cancelled, std::chrono::seconds(60));
  ASSERT_EQ(c["state"], "cancelled") << c.dump(2);
  EXPECT_EQ(b.vs->clock().speed(), 1.0);
  const std::lock_guard<std::mutex> lk(mu);
  EXPECT_EQ(calls, (std::vector<bool>{true, false, true, false})) << "once each way per job";
}
