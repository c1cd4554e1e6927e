// A terminal whose stream lags: every byte reaches the station 40 ms of wall time
// after the terminal sent it (a serial-to-Ethernet converter's buffer, a busy
// network). At 100× that is 4 s of device time, twice the settling time, so
// the samples that arrive just after the table reports "at rate" or "in
// position" were measured while it was still accelerating or moving. A step's
// window must still hold only samples taken at the step's rate or at rest: the
// window opens once the terminal's own output shows the table steady where the
// step wants it, for the settling time.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <string>

#include "job_bench.hpp"
#include "navcal/core/orientation.hpp"
#include "navcal/core/units.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"

using namespace navcal;
using namespace std::chrono_literals;
using nlohmann::json;

namespace {

using jobtest::gyro_truth;

/// The sample's output about and along the body axis that is up.
double up_rate_dps(const core::ImuSample& s, const std::string& orient) {
  const auto o = *core::parse_axis_up(orient);
  return core::vertical_sign(o) * core::radps_to_dps(s.gyro_radps[core::vertical_body_axis(o)]);
}
double up_force_mps2(const core::ImuSample& s, const std::string& orient) {
  const auto o = *core::parse_axis_up(orient);
  return core::vertical_sign(o) * s.accel_mps2[core::vertical_body_axis(o)];
}

}  // namespace

// Guards the window opening against a lagging stream: without the terminal's own
// check, the rate windows here began up to 4 s early, inside the acceleration
// (a K error of thousands of ppm), and the first dwell after a mount held
// samples taken before the terminal was turned.
TEST(LaggingTerminalLink, StepWindowsHoldOnlySamplesAtTheStepsRateOrAtRest) {
  jobtest::JobBench b(100.0, gyro_truth());
  b.vs->terminal().set_link_delay(40ms);
  const json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["scale_factor", "bias"],
      "params": {"scale_factor": {"rates_dps": [20, 100], "orientations": ["+z", "-z"], "min_record_s": 5, "settle_s": 2},
                 "bias": {"dwell_s": 30, "settle_s": 2}}})"),
                                     "tester");
  const std::int64_t id = job["id"];
  const json done = b.wait_finished(id, 300s);
  ASSERT_EQ(done["state"], "done") << done.dump(2);

  db::SampleStore store(b.db);
  int rate_steps = 0, dwells = 0;
  for (const auto& s : db::StepRepository(b.db).for_job(id)) {
    const auto samples = store.read_imu(id, "terminal.imu", s.t_start_ns, s.t_end_ns);
    ASSERT_GT(samples.size(), 100u) << s.kind << " " << s.seq;
    for (const auto& smp : samples) {
      // Every sample was taken with the step's axis up (not before a re-mount) …
      ASSERT_GT(up_force_mps2(smp, s.orientation), 9.0) << "step " << s.seq << " (" << s.orientation << " up) at "
                                                         << core::seconds_between(s.t_start_ns, smp.device_time_ns) << " s";
      // … and at the step's rate (or at rest), not while accelerating or moving.
      const double w = up_rate_dps(smp, s.orientation);
      if (s.kind == "rate") {
        ASSERT_NEAR(w / s.rate_dps, 1.0, 2e-3) << "step " << s.seq << " at "
                                               << core::seconds_between(s.t_start_ns, smp.device_time_ns) << " s";
      } else {
        ASSERT_LT(std::abs(w), 0.05) << "step " << s.seq << " at " << core::seconds_between(s.t_start_ns, smp.device_time_ns) << " s";
      }
    }
    (s.kind == "rate" ? rate_steps : dwells) += 1;
  }
  EXPECT_EQ(rate_steps, 8);
  EXPECT_EQ(dwells, 4);

  // And so the results agree with the truth.
  for (const json results = b.service->results(id)["results"]; const auto& r : results) {
    const double v = r["value"], U = r["U"];
    if (r["item"] == "scale_factor" && r["quantity"] == "K_error_ppm" && r["axis"] == "z") {
      EXPECT_NEAR(v, 60.0, 1.5 * U) << r.dump();
    }
    if (r["item"] == "bias" && r["axis"] == "z") {
      EXPECT_NEAR(v, 3.0, 1.5 * U) << r.dump();
    }
  }
}

// Guards the give-up path of the same check: a terminal whose accelerometers say
// its +z axis points down (here a −2 g bias on z: it reads −1 g, as a terminal
// mounted upside down or with a sign error in its output would)
// fails the step within the minute it is given, naming the terminal and what it
// reads, and leaves the table at rest.
TEST(LaggingTerminalLink, ATerminalThatDoesNotShowTheStepsPostureFailsTheStepSaying) {
  core::AccelErrorModel upside_down;
  upside_down.bias_mps2 = {0.0, 0.0, -2 * 9.80};
  jobtest::JobBench b(100.0, gyro_truth(), 39.9, upside_down);
  const json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias"],
      "params": {"bias": {"dwell_s": 30, "settle_s": 2}}})"),
                                     "tester");
  const json done = b.wait_finished(job["id"], 120s);
  ASSERT_EQ(done["state"], "failed") << done.dump(2);
  const std::string msg = done["message"];
  EXPECT_EQ(msg.rfind("terminal " + b.vs->terminal_endpoint() + ": its output did not show the table steady (+z up, heading 0°)", 0), 0u)
      << msg;
  EXPECT_NE(msg.find("the specific force along +z is -9."), std::string::npos) << msg;
  EXPECT_NE(msg.find("is the terminal mounted so?"), std::string::npos) << msg;
  EXPECT_EQ(b.vs->turntable().axis_truth(0).rate_radps, 0.0);
}
