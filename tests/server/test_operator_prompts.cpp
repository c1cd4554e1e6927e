// Operator prompts as jobs see them: the appearance checklist (§7.2.1) waits in
// awaiting_operator for each answer, the answers are on the record's operator
// stream, the results come from there; a cancel or a shutdown while waiting
// ends the job, and a resumed job asks only what is still open.
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <atomic>
#include <chrono>
#include <optional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "navcal/app/stations.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/jobs/refusal.hpp"

using namespace navcal;
using nlohmann::json;

namespace {

/// Waits until the job has an open prompt (it is awaiting the operator) and returns it.
json wait_open_prompt(jobtest::JobBench& b, std::int64_t id, std::chrono::seconds limit = std::chrono::seconds(30)) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    const json job = b.service->get(id);
    if (job["state"] == "awaiting_operator")
      for (const json prompts = b.service->prompts(id)["prompts"]; const auto& p : prompts)
        if (!p["answered"].get<bool>()) return p;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return nullptr;
}

/// The kind of the engine's refusal; nullopt when it accepted.
std::optional<server::jobs::RefusalKind> status_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const server::jobs::Refusal& e) {
    return e.kind();
  }
  return std::nullopt;
}

}  // namespace

TEST(OperatorPrompts, AppearanceWaitsForEveryAnswerAndResultsComeFromTheRecord) {
  jobtest::JobBench b(50.0, {});
  std::mutex m;
  std::vector<json> prompt_events;
  b.events.subscribe([&](const std::string& text) {
    const json j = json::parse(text);
    if (j["type"] == "prompt") {
      std::lock_guard lk(m);
      prompt_events.push_back(j);
    }
  });
  const std::int64_t id = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["appearance"]})"), "olga")["id"];
  std::vector<std::string> asked;
  for (int i = 0; i < 6; ++i) {
    const json p = wait_open_prompt(b, id);
    ASSERT_TRUE(p.is_object()) << "no open prompt " << i << ": " << b.service->get(id).dump();
    EXPECT_EQ(p["choices"], json::parse(R"(["pass","fail"])"));
    const std::string pid = p["id"];
    asked.push_back(pid);
    EXPECT_EQ(status_of([&] { b.service->answer_prompt(id, pid, "maybe", "", "olga"); }), server::jobs::RefusalKind::Invalid) << "not a choice";
    EXPECT_EQ(status_of([&] { b.service->answer_prompt(id, "appearance.nothing", "pass", "", "olga"); }), server::jobs::RefusalKind::NotFound);
    const bool fail = pid == "appearance.case";
    const json a = b.service->answer_prompt(id, pid, fail ? "fail" : "pass", fail ? "dent on the left side" : "", "olga");
    EXPECT_TRUE(a["answered"].get<bool>());
    EXPECT_EQ(a["answered_by"], "olga");
    EXPECT_EQ(status_of([&] { b.service->answer_prompt(id, pid, "pass", "", "mallory"); }), server::jobs::RefusalKind::Conflict) << "an answer is final";
  }
  const json done = b.wait_finished(id, std::chrono::seconds(60));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_EQ(asked.front(), "appearance.case");
  {
    std::lock_guard lk(m);
    EXPECT_EQ(prompt_events.size(), 6u) << "a WebSocket prompt message per line";
    if (!prompt_events.empty()) {
      EXPECT_EQ(prompt_events.front()["job_id"], id);
    }
  }

  const json results = b.service->results(id)["results"];
  ASSERT_EQ(results.size(), 6u) << results.dump(2);
  for (const auto& r : results) {
    EXPECT_EQ(r["item"], "appearance");
    EXPECT_EQ(r["quantity"], "pass");
    EXPECT_EQ(r["value"].get<double>(), r["axis"] == "case" ? 0.0 : 1.0) << r.dump();
  }
  // The record: every prompt and answer on the operator stream, each answered prompt a step.
  const auto events = db::SampleStore(b.db).read_events(id, "operator");
  EXPECT_EQ(events.size(), 12u);
  const auto steps = db::StepRepository(b.db).for_job(id);
  ASSERT_EQ(steps.size(), 6u);
  for (const auto& s : steps) {
    EXPECT_EQ(s.kind, "prompt");
    EXPECT_LE(s.t_start_ns, s.t_end_ns);
  }
  EXPECT_EQ(db::SampleStore(b.db).count_imu(id, "terminal.imu"), 0) << "no device was needed";
}

TEST(OperatorPrompts, ACancelWhileAwaitingTheOperatorEndsTheJob) {
  jobtest::JobBench b(50.0, {});
  const std::int64_t id = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["appearance", "bias"]})"), "olga")["id"];
  ASSERT_TRUE(wait_open_prompt(b, id).is_object());
  b.service->cancel(id, "olga");
  const json j = b.wait_finished(id, std::chrono::seconds(30));
  // wait_finished returns on any state but queued/running/analysing: awaiting_operator must be left too.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  json now = j;
  while (now["state"] == "awaiting_operator" && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    now = b.service->get(id);
  }
  EXPECT_EQ(now["state"], "cancelled") << now.dump(2);
}

TEST(OperatorPrompts, AResumedJobAsksOnlyWhatIsStillOpen) {
  jobtest::JobBench b(50.0, {});
  const std::int64_t id = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["appearance"]})"), "olga")["id"];
  for (int i = 0; i < 2; ++i) {
    const json p = wait_open_prompt(b, id);
    ASSERT_TRUE(p.is_object());
    b.service->answer_prompt(id, p["id"], "pass", "", "olga");
  }
  ASSERT_TRUE(wait_open_prompt(b, id).is_object());
  b.service->shutdown();  // the server stops while the third line waits
  EXPECT_EQ(b.service->get(id)["state"], "interrupted");

  b.service = std::make_unique<server::jobs::JobService>(b.db, b.events);
  b.service->add_station(app::virtual_station_entry(*b.vs));
  b.service->resume(id, "olga");
  std::vector<std::string> asked_after;
  for (int i = 0; i < 4; ++i) {
    const json p = wait_open_prompt(b, id);
    ASSERT_TRUE(p.is_object()) << b.service->get(id).dump();
    asked_after.push_back(p["id"]);
    b.service->answer_prompt(id, p["id"], "pass", "", "olga");
  }
  const json done = b.wait_finished(id, std::chrono::seconds(60));
  ASSERT_EQ(done["state"], "done") << done.dump(2);
  EXPECT_EQ(asked_after.front(), "appearance.display") << "the third line, asked again after the restart";
  EXPECT_EQ(b.service->results(id)["results"].size(), 6u);
  EXPECT_EQ(b.service->prompts(id)["prompts"].size(), 6u) << "each line asked once on the record";
}
