// The webhook dispatcher over the server's services, delivering to a real HTTP
// receiver on loopback: state changes only, signed; retries with back-off; the
// attempt log behind the admin API; pending deliveries across a restart.
#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "http_test_bench.hpp"
#include "navcal/api/json_mapping.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/db/webhooks.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/routes.hpp"
#include "navcal/server/webhooks/dispatcher.hpp"
#include "navcal/server/webhooks/protocol.hpp"
#include "webhook_receiver.hpp"

using namespace navcal;
using namespace std::chrono_literals;
using httptest::verifies;
using nlohmann::json;
namespace wh = server::webhooks;

namespace {

bool wait_until(const std::function<bool()>& done, std::chrono::seconds timeout = 60s) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return done();
}

json job(std::int64_t id, const std::string& state, std::int64_t revision) {
  return {{"id", id}, {"station", "virtual-1"}, {"state", state}, {"progress", 0.0}, {"message", "m"},
          {"revision", revision}};
}

void publish(server::EventBus& bus, const json& j) { bus.publish(json{{"type", "job.updated"}, {"job", j}}.dump()); }

wh::DispatcherConfig fast(std::vector<std::chrono::milliseconds> schedule) {
  wh::DispatcherConfig c;
  c.retry_schedule = std::move(schedule);
  c.jitter = 0;
  c.request_timeout = 20s;
  return c;
}

}  // namespace

class DispatcherTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    bench_ = new httptest::HttpBench("webhooks");
    admin_token_ = new std::string(bench_->auth->create_token("root", "admin"));
  }
  static void TearDownTestSuite() {
    delete admin_token_;
    delete bench_;
  }
  void TearDown() override {
    // Each test's webhooks end with it, so the next test's events go to its own only.
    for (const auto& w : repo().list(500))
      if (!w.revoked) repo().revoke(w.id);
  }

  static db::WebhookRepository repo() { return db::WebhookRepository(bench_->db); }

  db::WebhookRow add_webhook(const std::string& url, std::vector<std::string> events = {"job.state_changed"}) {
    db::WebhookRow w;
    w.url = url;
    w.events = std::move(events);
    w.secret = wh::new_secret();
    w.created_by = "root";
    return repo().add(w);
  }

  /// GET /api/v1/admin/webhooks/{id}/deliveries as the admin.
  json deliveries_via_api(std::int64_t webhook_id) {
    server::Router router(server::RouterConfig{}, *bench_->service, *bench_->auth);
    server::HttpRequest req;
    req.method = "GET";
    req.target = "/api/v1/admin/webhooks/" + std::to_string(webhook_id) + "/deliveries";
    req.headers = {{"Authorization", "Bearer " + *admin_token_}};
    const auto r = router.handle(req);
    EXPECT_EQ(r.status, 200) << r.body;
    return json::parse(r.body);
  }

  static httptest::HttpBench* bench_;
  static std::string* admin_token_;
};

httptest::HttpBench* DispatcherTest::bench_ = nullptr;
std::string* DispatcherTest::admin_token_ = nullptr;

// Guards what a receiver relies on: one signed POST per change of state (a job
// first seen counts), the payload's shape, and nothing for progress or for a
// snapshot that arrives late.
TEST_F(DispatcherTest, DeliversSignedStateChangesToARealReceiver) {
  httptest::WebhookReceiver receiver({200});
  const auto hook = add_webhook(receiver.url());
  const auto other = add_webhook("http://127.0.0.1:9/never", {"some.other_event"});
  wh::Dispatcher dispatcher(bench_->db, bench_->events, fast({0ms}));
  dispatcher.start();

  const auto t0 = std::chrono::system_clock::now();
  publish(bench_->events, job(900001, "queued", 1));
  auto got = receiver.wait_for(1);
  ASSERT_EQ(got.size(), 1u);
  const auto& first = got[0];
  EXPECT_EQ(first.method, "POST");
  EXPECT_EQ(first.target, "/hooks/navcal");
  EXPECT_EQ(first.header("content-type"), "application/json");
  EXPECT_EQ(first.header("webhook-id"), "job-900001-rev-1-state_changed");
  const auto ts = std::stoll(first.header("webhook-timestamp"));
  const auto now_s = std::chrono::duration_cast<std::chrono::seconds>(t0.time_since_epoch()).count();
  EXPECT_GE(ts, now_s - 1);
  EXPECT_LE(ts, now_s + 120);
  EXPECT_TRUE(first.header("webhook-signature").starts_with("v1,"));
  EXPECT_TRUE(verifies(first, hook.secret)) << "the signature verifies with the secret alone";
  EXPECT_FALSE(verifies(first, wh::new_secret())) << "and with no other secret";
  auto tampered = first;
  tampered.body.insert(tampered.body.size() - 1, " ");
  EXPECT_FALSE(verifies(tampered, hook.secret)) << "a body changed by one byte fails";

  const json body = json::parse(first.body);
  EXPECT_EQ(body["type"], "job.state_changed");
  EXPECT_TRUE(api::unix_ms_from_iso8601(body["timestamp"].get<std::string>()).has_value()) << body;
  EXPECT_EQ(body["data"]["job"], job(900001, "queued", 1));
  EXPECT_TRUE(body["data"]["previous_state"].is_null());

  publish(bench_->events, job(900001, "queued", 2));   // progress: same state
  publish(bench_->events, job(900001, "running", 3));  // a change
  publish(bench_->events, job(900001, "queued", 2));   // late: older than what was seen
  publish(bench_->events, job(900001, "running", 4));  // progress again
  publish(bench_->events, job(900001, "done", 5));     // a change
  got = receiver.wait_for(3);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(json::parse(got[1].body)["data"]["previous_state"], "queued");
  EXPECT_EQ(json::parse(got[1].body)["data"]["job"]["state"], "running");
  EXPECT_EQ(got[2].header("webhook-id"), "job-900001-rev-5-state_changed");
  EXPECT_EQ(json::parse(got[2].body)["data"]["previous_state"], "running");
  EXPECT_TRUE(verifies(got[2], hook.secret));
  dispatcher.stop();
  EXPECT_EQ(receiver.received().size(), 3u) << "nothing but the three changes";
  EXPECT_EQ(repo().attempts(hook.id, 10).size(), 3u);
  EXPECT_TRUE(repo().attempts(other.id, 10).empty()) << "a webhook for other events gets none";
  EXPECT_EQ(dispatcher.dropped_events(), 0u);
}

// A receiver failing first gets the same message again after each delay of the
// schedule, and every attempt is listed by the admin API.
TEST_F(DispatcherTest, RetriesWithBackOffAndListsEveryAttempt) {
  httptest::WebhookReceiver receiver({500, 503, 200});
  const auto hook = add_webhook(receiver.url());
  wh::Dispatcher dispatcher(bench_->db, bench_->events, fast({0ms, 300ms, 600ms, 600ms}));
  dispatcher.start();
  publish(bench_->events, job(900002, "running", 7));
  const auto got = receiver.wait_for(3);
  ASSERT_EQ(got.size(), 3u);
  for (const auto& r : got) {
    EXPECT_EQ(r.header("webhook-id"), "job-900002-rev-7-state_changed") << "the same message id on every attempt";
    EXPECT_EQ(r.body, got[0].body);
    EXPECT_TRUE(verifies(r, hook.secret));
  }
  // Each retry waited at least its delay after the failure before it (less 2 ms:
  // due times are whole milliseconds of the system clock).
  EXPECT_GE(got[1].at - got[0].at, 298ms);
  EXPECT_GE(got[2].at - got[1].at, 598ms);

  ASSERT_TRUE(wait_until([&] { return repo().attempts(hook.id, 10).size() == 3; }));
  const json page = deliveries_via_api(hook.id);
  ASSERT_EQ(page["deliveries"].size(), 3u) << page;
  EXPECT_TRUE(page["next_cursor"].is_null());
  const json& newest = page["deliveries"][0];
  EXPECT_EQ(newest["attempt"], 3);
  EXPECT_EQ(newest["outcome"], "delivered");
  EXPECT_EQ(newest["http_status"], 200);
  EXPECT_TRUE(newest["error"].is_null());
  EXPECT_TRUE(newest["next_attempt_at"].is_null());
  EXPECT_EQ(newest["event_type"], "job.state_changed");
  EXPECT_EQ(newest["event_id"], "job-900002-rev-7-state_changed");
  const json& second = page["deliveries"][1];
  EXPECT_EQ(second["attempt"], 2);
  EXPECT_EQ(second["outcome"], "failed");
  EXPECT_EQ(second["http_status"], 503);
  EXPECT_NE(second["error"].get<std::string>().find("503"), std::string::npos) << second;
  EXPECT_TRUE(second["next_attempt_at"].is_string());
  const json& oldest = page["deliveries"][2];
  EXPECT_EQ(oldest["attempt"], 1);
  EXPECT_EQ(oldest["http_status"], 500);
  EXPECT_GE(oldest["duration_ms"].get<std::int64_t>(), 0);
  const auto first_at = api::unix_ms_from_iso8601(oldest["attempted_at"].get<std::string>());
  const auto retry_due = api::unix_ms_from_iso8601(oldest["next_attempt_at"].get<std::string>());
  ASSERT_TRUE(first_at && retry_due);
  EXPECT_GE(*retry_due - *first_at, 300) << "the schedule's second delay";
  EXPECT_EQ(repo().due(std::numeric_limits<std::int64_t>::max(), 10).size(), 0u) << "nothing left pending";
}

TEST_F(DispatcherTest, GivesUpWhenTheScheduleIsUsedUp) {
  httptest::WebhookReceiver receiver({500});
  const auto hook = add_webhook(receiver.url());
  wh::Dispatcher dispatcher(bench_->db, bench_->events, fast({0ms, 100ms}));
  dispatcher.start();
  publish(bench_->events, job(900003, "failed", 2));
  ASSERT_EQ(receiver.wait_for(2).size(), 2u);
  ASSERT_TRUE(wait_until([&] { return repo().attempts(hook.id, 10).size() == 2; }));
  const auto attempts = repo().attempts(hook.id, 10);
  EXPECT_EQ(attempts[0].attempt, 2);
  EXPECT_EQ(attempts[0].next_attempt_at_ms, 0) << "no third attempt is planned";
  EXPECT_EQ(repo().delivery(attempts[0].delivery_id)->state, "failed");
}

// The queue is in the database: a dispatcher started over the same file (a new
// connection, as after a restart) sends what the previous one left pending.
TEST_F(DispatcherTest, PendingDeliveriesSurviveARestart) {
  httptest::WebhookReceiver receiver({500, 200});
  const auto hook = add_webhook(receiver.url());
  {
    wh::Dispatcher before(bench_->db, bench_->events, fast({0ms, 1h}));
    before.start();
    publish(bench_->events, job(900004, "analysing", 11));
    ASSERT_EQ(receiver.wait_for(1).size(), 1u);
    ASSERT_TRUE(wait_until([&] { return repo().attempts(hook.id, 10).size() == 1; }));
    before.stop();
  }
  // The hour passes while the server is down.
  ASSERT_EQ(repo().due(std::numeric_limits<std::int64_t>::max(), 10).size(), 1u) << "still pending";
  bench_->db->exec("UPDATE webhook_deliveries SET next_attempt_at_ms = next_attempt_at_ms - 3600000");
  const auto reopened = db::Database::open(bench_->db->path());
  wh::Dispatcher after(reopened, bench_->events, fast({0ms, 1h}));
  after.start();
  const auto got = receiver.wait_for(2);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[1].header("webhook-id"), got[0].header("webhook-id"));
  EXPECT_EQ(got[1].body, got[0].body);
  EXPECT_TRUE(verifies(got[1], hook.secret));
  ASSERT_TRUE(wait_until([&] { return db::WebhookRepository(reopened).attempts(hook.id, 10).size() == 2; }));
  const auto attempts = db::WebhookRepository(reopened).attempts(hook.id, 10);
  EXPECT_EQ(attempts[0].attempt, 2);
  EXPECT_EQ(attempts[0].http_status, 200);
  EXPECT_EQ(repo().delivery(attempts[0].delivery_id)->state, "delivered");
}

// Stopping in the middle of an attempt does not wait for a slow receiver: the
// attempt is logged as interrupted and sent again at the next start.
TEST_F(DispatcherTest, AnAttemptCutShortByStopIsSentAgainAtTheNextStart) {
  httptest::WebhookReceiver receiver({200}, 3s);
  const auto hook = add_webhook(receiver.url());
  {
    wh::Dispatcher before(bench_->db, bench_->events, fast({0ms, 1h}));
    before.start();
    publish(bench_->events, job(900005, "cancelled", 3));
    ASSERT_EQ(receiver.wait_for(1).size(), 1u);
    before.stop();
  }
  auto attempts = repo().attempts(hook.id, 10);
  ASSERT_EQ(attempts.size(), 1u);
  EXPECT_NE(attempts[0].error.find("interrupted"), std::string::npos) << attempts[0].error;
  EXPECT_GT(attempts[0].next_attempt_at_ms, 0) << "retried, not given up";
  wh::Dispatcher after(bench_->db, bench_->events, fast({0ms, 1h}));
  after.start();
  ASSERT_EQ(receiver.wait_for(2).size(), 2u);
  ASSERT_TRUE(wait_until([&] { return repo().attempts(hook.id, 10).size() == 2; }));
  attempts = repo().attempts(hook.id, 10);
  EXPECT_EQ(attempts[0].http_status, 200);
  EXPECT_TRUE(attempts[0].error.empty());
}

// End to end: a real job on the virtual station, its state changes as the
// engine publishes them. The first one seen may already be `running` (the
// runner can take the job before its creation is published): each message
// names the state before it, so the chain is checked, not the first state.
TEST_F(DispatcherTest, ARealJobsStateChangesReachTheReceiver) {
  httptest::WebhookReceiver receiver({200});
  const auto hook = add_webhook(receiver.url());
  wh::Dispatcher dispatcher(bench_->db, bench_->events, fast({0ms}));
  dispatcher.start();
  const json created = bench_->service->create(json::parse(httptest::kSmallJob), "lims");
  const std::int64_t id = created["id"];
  const auto got = receiver.wait_for(2);
  bench_->service->cancel(id, "lims");
  ASSERT_GE(got.size(), 2u);
  json previous = nullptr;
  for (std::size_t i = 0; i < 2; ++i) {
    const json m = json::parse(got[i].body);
    EXPECT_EQ(m["type"], "job.state_changed");
    EXPECT_EQ(m["data"]["job"]["id"], id);
    EXPECT_EQ(m["data"]["previous_state"], previous) << "message " << i << ": " << m;
    EXPECT_NE(m["data"]["job"]["state"], previous) << "a change of state";
    EXPECT_TRUE(verifies(got[i], hook.secret));
    previous = m["data"]["job"]["state"];
  }
  // The job in the payload is the job as GET /api/v1/jobs/{id} gives it.
  const json first = json::parse(got[0].body)["data"]["job"];
  const json now = bench_->service->get(id);
  for (const char* key : {"id", "station", "items", "params", "created_by", "created_at", "priority", "deviations"})
    EXPECT_EQ(first[key], now[key]) << key;
  for (auto it = now.begin(); it != now.end(); ++it) EXPECT_TRUE(first.contains(it.key())) << it.key();
}

// A job that the last process left running becomes `interrupted` when the
// server starts again. That is a change of state like any other: audited once,
// and the LIMS hears of it (previous_state null: this process never saw the job
// run). Before, the job changed state in the database only.
TEST_F(DispatcherTest, AJobInterruptedByARestartReachesTheReceiver) {
  httptest::TempDir dir("webhooks-restart");
  auto db = db::Database::open((dir.path / "navcal.db").string());
  const std::string request =
      server::jobs::parse_job_request(json::parse(httptest::kSmallJob), {}).to_json().dump();
  std::int64_t id = 0;
  {
    db::JobRepository jobs(db);
    id = jobs.create("virtual-1", request, "lims", 0);
    ASSERT_TRUE(jobs.transition(id, "queued", "running", "recording"));
  }
  httptest::WebhookReceiver receiver({200});
  db::WebhookRow w;
  w.url = receiver.url();
  w.events = {"job.state_changed"};
  w.secret = wh::new_secret();
  w.created_by = "root";
  w = db::WebhookRepository(db).add(w);

  server::EventBus events;
  wh::Dispatcher dispatcher(db, events, fast({0ms}));
  dispatcher.start();
  server::jobs::JobService restarted(db, events);  // the next start of the server
  const auto got = receiver.wait_for(1);
  ASSERT_EQ(got.size(), 1u);
  const json m = json::parse(got[0].body);
  EXPECT_EQ(m["type"], "job.state_changed");
  EXPECT_EQ(m["data"]["job"]["id"], id);
  EXPECT_EQ(m["data"]["job"]["state"], "interrupted");
  EXPECT_EQ(m["data"]["previous_state"], nullptr);
  EXPECT_TRUE(verifies(got[0], w.secret));
  {
    auto st = db->prepare("SELECT COUNT(*) FROM audit_log WHERE action = 'job.interrupted' AND detail LIKE ?");
    st.bind(1, "job " + std::to_string(id) + ":%");
    ASSERT_TRUE(st.step());
    EXPECT_EQ(st.col_int(0), 1);
  }  // a statement holds the connection: let it go before the dispatcher stops
  restarted.shutdown();
  dispatcher.stop();
}
