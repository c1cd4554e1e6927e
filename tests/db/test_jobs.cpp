// Jobs and procedure steps.
#include <algorithm>
#include <chrono>
#include <thread>

#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace navcal::db::test {
namespace {

std::int64_t unix_ms_now() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

class JobsTest : public DbTest {
 protected:
  JobRepository jobs{db};
};

TEST_F(JobsTest, CreateQueuesWithZeroProgress) {
  const auto before = unix_ms_now();
  const auto id = jobs.create("station-1", R"({"kind":"first"})", "alice");
  const auto after = unix_ms_now();
  auto j = jobs.get(id);
  ASSERT_TRUE(j.has_value());
  EXPECT_EQ(j->id, id);
  EXPECT_EQ(j->station, "station-1");
  EXPECT_EQ(j->state, "queued");
  EXPECT_EQ(j->progress, 0.0);
  EXPECT_EQ(j->message, "");
  EXPECT_EQ(j->request_json, R"({"kind":"first"})");
  EXPECT_EQ(j->created_by, "alice");
  EXPECT_GE(j->created_at_ms, before);
  EXPECT_LE(j->created_at_ms, after);
  EXPECT_EQ(j->started_at_ms, 0);
  EXPECT_EQ(j->finished_at_ms, 0);
  EXPECT_FALSE(jobs.get(id + 1).has_value());
  EXPECT_THROW(jobs.create("", "{}", "alice"), DbError);
}

// Guards the deviations a running job adds (an environment hold): appended
// in order to the stored request's list, created when the request has none.
TEST_F(JobsTest, DeviationsAreAppendedToTheStoredRequest) {
  const auto id = jobs.create("st1", R"({"items":["bias"],"deviations":["bias: dwell 30 s"]})", "alice");
  const auto rev = jobs.get(id)->revision;
  jobs.add_deviation(id, "environment: held 60 s");
  jobs.add_deviation(id, "quote \" and ünïcode");
  const auto j = nlohmann::json::parse(jobs.get(id)->request_json);
  EXPECT_EQ(j["deviations"], nlohmann::json({"bias: dwell 30 s", "environment: held 60 s", "quote \" and ünïcode"}));
  EXPECT_EQ(j["items"], nlohmann::json({"bias"}));
  EXPECT_EQ(jobs.get(id)->revision, rev + 2);
  const auto bare = jobs.create("st1", R"({"items":["bias"]})", "alice");
  jobs.add_deviation(bare, "environment: held");
  EXPECT_EQ(nlohmann::json::parse(jobs.get(bare)->request_json)["deviations"], nlohmann::json({"environment: held"}));
  EXPECT_THROW(jobs.add_deviation(bare + 100, "x"), DbError);
}

TEST_F(JobsTest, LifecycleStampsStartAndFinish) {
  const auto id = jobs.create("st1", "{}", "alice");
  jobs.set_state(id, "running", "rate table spinning up");
  auto j = *jobs.get(id);
  EXPECT_EQ(j.state, "running");
  EXPECT_EQ(j.message, "rate table spinning up");
  EXPECT_GT(j.started_at_ms, 0);
  EXPECT_EQ(j.finished_at_ms, 0);
  const auto started = j.started_at_ms;

  jobs.set_progress(id, 0.25, "scale factor, rate 3 of 12");
  j = *jobs.get(id);
  EXPECT_EQ(j.progress, 0.25);
  EXPECT_EQ(j.message, "scale factor, rate 3 of 12");

  // A pause for the operator and back keeps the first start time.
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  jobs.set_state(id, "awaiting_operator", "mount the unit +z up");
  jobs.set_state(id, "running", "resumed");
  EXPECT_EQ(jobs.get(id)->started_at_ms, started);
  EXPECT_EQ(jobs.get(id)->finished_at_ms, 0);

  jobs.set_progress(id, 1.0, "finished");
  jobs.set_state(id, "done", "");
  j = *jobs.get(id);
  EXPECT_EQ(j.state, "done");
  EXPECT_GE(j.finished_at_ms, started);
  EXPECT_EQ(j.progress, 1.0);
}

TEST_F(JobsTest, EveryFinishedStateStampsFinishedAt) {
  for (const char* state : {"done", "failed", "cancelled", "interrupted"}) {
    const auto id = jobs.create("st1", "{}", "a");
    jobs.set_state(id, state, "why");
    EXPECT_GT(jobs.get(id)->finished_at_ms, 0) << state;
    EXPECT_EQ(jobs.get(id)->started_at_ms, 0) << state << " without running";
  }
}

TEST_F(JobsTest, BadUpdatesAreRefused) {
  const auto id = jobs.create("st1", "{}", "a");
  EXPECT_THROW(jobs.set_state(id + 100, "running", ""), DbError);
  EXPECT_THROW(jobs.set_progress(id + 100, 0.5, ""), DbError);
  EXPECT_THROW(jobs.set_progress(id, 1.5, ""), DbError);
  EXPECT_THROW(jobs.set_progress(id, -0.1, ""), DbError);
  EXPECT_THROW(jobs.set_progress(id, std::nan(""), ""), DbError);
  EXPECT_THROW(jobs.set_state(id, "", ""), DbError);
  EXPECT_THROW(jobs.list(0), DbError);
  EXPECT_EQ(jobs.get(id)->progress, 0.0);
}

TEST_F(JobsTest, ListIsNewestFirstAndPagesByCursor) {
  std::vector<std::int64_t> ids;
  for (int i = 0; i < 5; ++i) ids.push_back(jobs.create("st1", "{}", "u" + std::to_string(i)));
  auto page = jobs.list(2);
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].id, ids[4]);
  EXPECT_EQ(page[1].id, ids[3]);
  page = jobs.list(2, page.back().id);
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].id, ids[2]);
  EXPECT_EQ(page[1].id, ids[1]);
  page = jobs.list(2, page.back().id);
  ASSERT_EQ(page.size(), 1u);
  EXPECT_EQ(page[0].id, ids[0]);
  EXPECT_TRUE(jobs.list(2, page.back().id).empty());
  EXPECT_EQ(jobs.list(100).size(), 5u);
}

TEST_F(JobsTest, NextQueuedIsOldestFirstPerStation) {
  const auto a = jobs.create("st1", "{}", "a");
  const auto b = jobs.create("st2", "{}", "b");
  const auto c = jobs.create("st1", "{}", "c");
  EXPECT_EQ(jobs.next_queued("st1")->id, a);
  EXPECT_EQ(jobs.next_queued("st2")->id, b);
  EXPECT_FALSE(jobs.next_queued("st3").has_value());
  jobs.set_state(a, "running", "");
  EXPECT_EQ(jobs.next_queued("st1")->id, c);
  jobs.set_state(c, "cancelled", "");
  EXPECT_FALSE(jobs.next_queued("st1").has_value());
}

// The queue: higher priority first, then first come first served, per station.
TEST_F(JobsTest, QueueOrdersByPriorityThenArrival) {
  const auto a = jobs.create("st1", "{}", "a");
  const auto b = jobs.create("st1", "{}", "b", 3);
  const auto c = jobs.create("st1", "{}", "c", 3);
  const auto d = jobs.create("st2", "{}", "d", 9);
  EXPECT_EQ(jobs.queued_count("st1"), 3);
  std::vector<std::int64_t> order;
  while (auto j = jobs.claim_next("st1", "started")) {
    EXPECT_EQ(j->state, "running");
    EXPECT_EQ(j->message, "started");
    EXPECT_GT(j->started_at_ms, 0);
    order.push_back(j->id);
  }
  EXPECT_EQ(order, (std::vector<std::int64_t>{b, c, a}));
  EXPECT_EQ(jobs.queued_count("st1"), 0);
  EXPECT_EQ(jobs.get(d)->state, "queued") << "another station's queue is its own";
}

// Compare-and-set: a state is left once. A cancel that lost the race to the
// runner finds the job running; a job cancelled first is never claimed.
TEST_F(JobsTest, TransitionsAreCompareAndSet) {
  const auto a = jobs.create("st1", "{}", "a");
  EXPECT_TRUE(jobs.transition(a, "queued", "cancelled", "cancelled by a"));
  EXPECT_FALSE(jobs.transition(a, "queued", "cancelled", "again")) << "the state was left already";
  EXPECT_FALSE(jobs.claim_next("st1", "started").has_value()) << "a cancelled job can never start";
  EXPECT_EQ(jobs.get(a)->message, "cancelled by a");
  EXPECT_GT(jobs.get(a)->finished_at_ms, 0);

  const auto b = jobs.create("st1", "{}", "b");
  ASSERT_EQ(jobs.claim_next("st1", "started")->id, b);
  EXPECT_FALSE(jobs.transition(b, "queued", "cancelled", "too late")) << "the runner took it first";
  EXPECT_EQ(jobs.get(b)->state, "running");
  jobs.set_progress(b, 0.96, "nearly");
  EXPECT_TRUE(jobs.transition(b, "running", "done", "finished"));
  EXPECT_EQ(jobs.get(b)->progress, 1.0) << "a job is never seen done at less than full progress";
  EXPECT_FALSE(jobs.transition(b + 100, "queued", "running", "")) << "no such job";
  EXPECT_THROW(jobs.transition(b, "", "done", ""), DbError);
}

// Every change of a job row raises its revision, so a client holding two
// snapshots (a REST reply and a WebSocket event) keeps the newer one.
TEST_F(JobsTest, EveryChangeRaisesTheRevision) {
  const auto a = jobs.create("st1", "{}", "a");
  std::int64_t last = jobs.get(a)->revision;
  const auto raised = [&] {
    const auto now = jobs.get(a)->revision;
    const bool up = now > last;
    last = now;
    return up;
  };
  ASSERT_TRUE(jobs.claim_next("st1", "started"));
  EXPECT_TRUE(raised());
  jobs.set_progress(a, 0.5, "half way");
  EXPECT_TRUE(raised());
  EXPECT_TRUE(jobs.transition(a, "running", "done", "finished"));
  EXPECT_TRUE(raised());
  EXPECT_FALSE(jobs.transition(a, "running", "failed", "refused"));
  EXPECT_FALSE(raised()) << "a refused compare-and-set changes nothing";
  jobs.set_state(a, "interrupted", "");
  EXPECT_TRUE(raised());
}

// Many cancels racing one runner over a queue: each job either ran or was
// cancelled, never both, and no cancelled job was claimed.
TEST_F(JobsTest, CancelRacingTheRunnerNeverStartsACancelledJob) {
  constexpr int kJobs = 200;
  std::vector<std::int64_t> ids;
  for (int i = 0; i < kJobs; ++i) ids.push_back(jobs.create("st1", "{}", "a"));
  std::vector<std::int64_t> claimed, cancelled;
  std::thread runner([&] {
    JobRepository r(db);
    for (int idle = 0; idle < 50;) {
      if (auto j = r.claim_next("st1", "started")) {
        claimed.push_back(j->id);
        r.transition(j->id, "running", "done", "");
      } else {
        ++idle;
        std::this_thread::yield();
      }
    }
  });
  JobRepository canceller(db);
  for (auto id : ids)
    if (canceller.transition(id, "queued", "cancelled", "")) cancelled.push_back(id);
  runner.join();
  EXPECT_EQ(claimed.size() + cancelled.size(), static_cast<std::size_t>(kJobs));
  for (auto id : cancelled) {
    EXPECT_EQ(std::count(claimed.begin(), claimed.end(), id), 0) << "job " << id << " was cancelled and started";
    EXPECT_EQ(jobs.get(id)->state, "cancelled");
    EXPECT_EQ(jobs.get(id)->started_at_ms, 0);
  }
  for (auto id : claimed) EXPECT_EQ(jobs.get(id)->state, "done");
}

TEST_F(JobsTest, MarkRunningInterruptedAtStartUp) {
  const auto a = jobs.create("st1", "{}", "a");
  const auto b = jobs.create("st2", "{}", "b");
  const auto c = jobs.create("st3", "{}", "c");
  const auto d = jobs.create("st4", "{}", "d");
  jobs.set_state(c, "running", "");
  jobs.set_state(a, "running", "");
  jobs.set_state(d, "done", "");
  reopen();  // as after a crash
  JobRepository after(db);
  EXPECT_EQ(after.mark_running_interrupted(), (std::vector<std::int64_t>{a, c}));
  for (auto id : {a, c}) {
    const auto j = *after.get(id);
    EXPECT_EQ(j.state, "interrupted");
    EXPECT_GT(j.finished_at_ms, 0);
    EXPECT_FALSE(j.message.empty());
  }
  EXPECT_EQ(after.get(b)->state, "queued");
  EXPECT_EQ(after.get(d)->state, "done");
  EXPECT_TRUE(after.mark_running_interrupted().empty());
  // An interrupted job may be resumed: it runs again and is no longer finished.
  after.set_state(a, "running", "resumed");
  EXPECT_EQ(after.get(a)->finished_at_ms, 0);
}

TEST_F(JobsTest, StepsAreReadInOrderAndAppendOnly) {
  const auto job = jobs.create("st1", "{}", "a");
  StepRepository steps(db);
  StepRow s;
  s.job_id = job;
  s.item = "scale_factor";
  s.kind = "rate";
  s.orientation = "+z";
  s.heading_deg = 12.5;
  s.rate_dps = -100.0;
  s.t_start_ns = 1'000'000'000;
  s.t_end_ns = 61'000'000'000;
  s.params_json = R"({"turns":10})";
  s.seq = 2;
  const auto id2 = steps.add(s);
  s.seq = 1;
  s.rate_dps = 100.0;
  const auto id1 = steps.add(s);
  const auto got = steps.for_job(job);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].id, id1);
  EXPECT_EQ(got[0].seq, 1);
  EXPECT_EQ(got[0].rate_dps, 100.0);
  EXPECT_EQ(got[1].id, id2);
  EXPECT_EQ(got[1].seq, 2);
  EXPECT_EQ(got[1].item, "scale_factor");
  EXPECT_EQ(got[1].kind, "rate");
  EXPECT_EQ(got[1].orientation, "+z");
  EXPECT_EQ(got[1].heading_deg, 12.5);
  EXPECT_EQ(got[1].rate_dps, -100.0);
  EXPECT_EQ(got[1].t_start_ns, 1'000'000'000);
  EXPECT_EQ(got[1].t_end_ns, 61'000'000'000);
  EXPECT_EQ(got[1].params_json, R"({"turns":10})");
  EXPECT_TRUE(steps.for_job(job + 1).empty());

  try {
    steps.add(s);
    FAIL() << "a second step 1";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("exists"), std::string::npos) << e.what();
  }
  s.seq = 3;
  s.t_end_ns = s.t_start_ns - 1;
  EXPECT_THROW(steps.add(s), DbError);
  s.job_id = job + 1000;
  s.t_end_ns = s.t_start_ns;
  EXPECT_THROW(steps.add(s), DbError) << "unknown job";
}

}  // namespace
}  // namespace navcal::db::test
