// Job steps under every device fault: a scale-factor job runs on the in-process
// virtual station (real Modbus TCP, real terminal TCP stream, SQLite), the table
// is set turning, one device fault is injected, and the job must end "failed"
// with a message that names the device and the fault, every axis of the table
// (the emulator's own truth) must be at rest within 1 s of the failure, and every
// sample the message says was kept must be in the database.
//
// The dropped-connection and stalled-replies faults have their own tests in
// test_scale_factor_job.cpp (DroppedTurntableLinkFailsSafely,
// StalledTurntableRepliesFailTheJobSafely); this file covers the others.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <optional>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "job_bench.hpp"
#include "navcal/core/units.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/emulators/turntable_emulator.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"

using namespace navcal;
using namespace std::chrono_literals;
using nlohmann::json;
using drivers::emulators::TableFault;

namespace {

enum class Fault { ModbusException, CorruptReplies, SoftEStop, HardwareEStop, WatchdogExpiry, TerminalSilent, TerminalGarbageOnly };

struct JobFaultCase {
  const char* name;
  Fault fault;
  bool terminal_fault;             ///< the message must name the terminal (else the turntable)
  std::vector<std::string> words;  ///< each must appear in the message
  /// When set: the message must hold "<count> <count_of>" with count > 0 (e.g. "12 lines rejected").
  const char* count_of = nullptr;
  /// Inject once the job records a rate step (else as soon as the table turns, while it accelerates).
  bool while_recording = false;
};

void inject(jobtest::JobBench& b, Fault f) {
  auto& table = b.vs->turntable();
  auto& terminal = b.vs->terminal();
  switch (f) {
    case Fault::ModbusException: table.inject(TableFault::ModbusException); break;
    case Fault::CorruptReplies: table.inject(TableFault::CorruptReplies); break;
    case Fault::SoftEStop: table.inject(TableFault::SoftEStop); break;
    case Fault::HardwareEStop: table.inject(TableFault::HardwareEStop); break;
    case Fault::WatchdogExpiry: table.inject(TableFault::WatchdogExpiry); break;
    case Fault::TerminalSilent: terminal.set_silent(true); break;
    case Fault::TerminalGarbageOnly: terminal.set_garbage_only(true); break;
  }
}

core::GyroErrorModel gyro_model() {
  core::GyroErrorModel g;
  g.scale_factor_error = {120e-6, -80e-6, 50e-6};
  g.bias_radps = {core::dph_to_radps(0.5), core::dph_to_radps(-0.3), core::dph_to_radps(0.8)};
  g.arw_radpsqrts = core::dpsh_to_radpssqrt(0.05);
  return g;
}

/// The emulator's at-rest time once it has one, within `limit` (wall time).
std::optional<std::chrono::steady_clock::time_point> wait_at_rest(jobtest::JobBench& b, std::chrono::seconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  for (;;) {
    if (auto t = b.vs->turntable().at_rest_since()) return t;
    if (std::chrono::steady_clock::now() > deadline) return std::nullopt;
    std::this_thread::sleep_for(10ms);
  }
}

}  // namespace

class JobUnderDeviceFault : public ::testing::TestWithParam<JobFaultCase> {};

// Guards the issue's three promises for each fault: the step fails with a message
// a lab engineer can act on (device first, then the fault in words), the table is
// at rest within 1 s, and the technical record holds every sample the job read.
TEST_P(JobUnderDeviceFault, StepFailsNamingTheDeviceAndFaultTableRestsAndSamplesAreKept) {
  const JobFaultCase& fc = GetParam();
  // A modest virtual speed: the job, the emulators and SQLite share 2 loaded cores.
  jobtest::JobBench b(25.0, gyro_model());
  json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor"],
      "params": {"scale_factor": {"rates_dps": [20, 100], "min_record_s": 30}}})"), "tester");
  const std::int64_t id = job["id"];

  // Wait until the table turns (the first rate step), then inject the fault.
  b.wait_inner_rate([](double w) { return std::abs(w) >= core::dps_to_radps(10); }, 120s);
  ASSERT_GT(std::abs(b.inner_rate_radps()), core::dps_to_radps(10)) << b.service->get(id).dump(2);
  if (fc.while_recording) {
    const auto deadline = std::chrono::steady_clock::now() + 120s;
    while (b.service->get(id)["message"].get<std::string>().find(": recording") == std::string::npos &&
           std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(5ms);
    ASSERT_NE(b.service->get(id)["message"].get<std::string>().find(": recording"), std::string::npos) << b.service->get(id).dump(2);
  }
  ASSERT_FALSE(b.vs->turntable().at_rest_since().has_value());
  inject(b, fc.fault);

  const json done = b.wait_finished(id, 120s);
  const auto observed = std::chrono::steady_clock::now();
  ASSERT_EQ(done["state"], "failed") << done.dump(2);
  const std::string msg = done["message"];
  RecordProperty("message", msg);

  // The device first, as DeviceError puts it, then the fault in words.
  const std::string device = fc.terminal_fault ? "terminal " + b.vs->terminal_endpoint() : "turntable " + b.vs->turntable_endpoint();
  EXPECT_EQ(msg.rfind(device + ": ", 0), 0u) << msg;
  for (const auto& w : fc.words) EXPECT_NE(msg.find(w), std::string::npos) << "'" << w << "' missing in: " << msg;
  if (fc.count_of) {
    std::smatch m;
    const std::regex count_re("([0-9]+) " + std::string(fc.count_of));
    ASSERT_TRUE(std::regex_search(msg, m, count_re)) << "no count of '" << fc.count_of << "' in: " << msg;
    EXPECT_GT(std::stoll(m[1].str()), 0) << msg;
  }

  // At rest by the emulator's truth. The bound runs from our observation of the
  // failure, which comes after the runner detected it (the runner stops the table,
  // flushes the record and writes "failed" before wait_finished, polling every
  // 50 ms, can see it): rest ≤ observed + 1 s is implied by "at rest within 1 s of
  // detection" and is looser than it only by that bookkeeping and polling delay.
  // A rest before the observation (a negative figure) passes: the table stopped
  // itself (e-stop, watchdog) before the job noticed. The bound is not measured
  // from the injection: a silent terminal is detected only after its 3 s timeout.
  const auto rest = wait_at_rest(b, 10s);
  ASSERT_TRUE(rest.has_value()) << "the table never came to rest after: " << msg;
  const double rest_after_observed_s = std::chrono::duration<double>(*rest - observed).count();
  EXPECT_LE(rest_after_observed_s, 1.0) << "the table came to rest " << rest_after_observed_s << " s after the failure was seen";
  for (int axis = 0; axis < 3; ++axis) EXPECT_EQ(b.vs->turntable().axis_truth(axis).rate_radps, 0.0) << "axis " << axis;
  RecordProperty("rest_after_observed_failure_s", std::to_string(rest_after_observed_s));

  // The samples the message says were kept are the ones in the database, and some were.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(msg, m, std::regex(R"(\(([0-9]+) samples(, [^()]*)? kept in the record\)$)"))) << msg;
  const std::int64_t kept = std::stoll(m[1].str());
  EXPECT_GT(kept, 0) << msg;
  db::SampleStore store(b.db);
  EXPECT_EQ(store.count_imu(id, "terminal.imu"), kept) << msg;
  EXPECT_TRUE(b.service->results(id)["results"].empty());
}

INSTANTIATE_TEST_SUITE_P(
    EveryFault, JobUnderDeviceFault,
    ::testing::Values(
        // Every request answered with SERVER_DEVICE_FAILURE: the driver's verdict with libmodbus' reason.
        JobFaultCase{"ModbusException", Fault::ModbusException, false, {"link lost after 3 failed polls", "device or server failure", "its own watchdog decelerates"}},
        // Replies for the wrong transaction: the driver's verdict with libmodbus' reason.
        JobFaultCase{"CorruptReplies", Fault::CorruptReplies, false, {"link lost after 3 failed polls (", "its own watchdog decelerates"}},
        JobFaultCase{"SoftEStop", Fault::SoftEStop, false, {"e-stop active", "decelerated every axis to rest"}},
        JobFaultCase{"HardwareEStop", Fault::HardwareEStop, false, {"e-stop active", "release the e-stop"}},
        JobFaultCase{"WatchdogExpiry", Fault::WatchdogExpiry, false, {"watchdog tripped", "heartbeat", "resets the latched fault"}},
        // The same checks guard the recording of a rate step, not only the acceleration.
        JobFaultCase{.name = "SoftEStopWhileRecording", .fault = Fault::SoftEStop, .terminal_fault = false,
                     .words = {"e-stop active while recording +x up, +20 °/s"}, .while_recording = true},
        JobFaultCase{.name = "WatchdogExpiryWhileRecording", .fault = Fault::WatchdogExpiry, .terminal_fault = false,
                     .words = {"watchdog tripped while recording +x up, +20 °/s"}, .while_recording = true},
        JobFaultCase{.name = "ModbusExceptionWhileRecording", .fault = Fault::ModbusException, .terminal_fault = false,
                     .words = {"link lost after 3 failed polls (Slave device or server failure)"}, .while_recording = true},
        JobFaultCase{"TerminalSilent", Fault::TerminalSilent, true, {"silent for 3.0 s", "no byte received"}},
        // Bytes arrive, never a valid sample: how many lines were rejected, and for what.
        JobFaultCase{"TerminalGarbageOnly", Fault::TerminalGarbageOnly, true,
                     {"no valid IMU sample for 3.0 s", "bytes arrived", "rejected in that time", "checksum", "baud rate"},
                     "lines rejected"}),
    [](const ::testing::TestParamInfo<JobFaultCase>& i) { return std::string(i.param.name); });
