// Webhooks, their queued deliveries and attempt log; stored Idempotency-Keys.
#include "navcal/db/idempotency.hpp"
#include "navcal/db/webhooks.hpp"
#include "test_support.hpp"

namespace navcal::db::test {
namespace {

class WebhooksTest : public DbTest {
 protected:
  WebhookRow hook(const std::string& url, std::vector<std::string> events = {"job.state_changed"}) {
    WebhookRow w;
    w.url = url;
    w.description = "LIMS at " + url;
    w.events = std::move(events);
    w.secret = "whsec_c2VjcmV0LXNlY3JldC1zZWNyZXQtc2VjcmV0";
    w.created_by = "root";
    return repo.add(w);
  }
  WebhookAttemptRow attempt_of(const WebhookDeliveryRow& d, const std::string& error, std::int64_t next_at,
                               int status = 0) {
    WebhookAttemptRow a;
    a.delivery_id = d.id;
    a.webhook_id = d.webhook_id;
    a.event_id = d.event_id;
    a.event_type = d.event_type;
    a.attempt = d.attempts + 1;
    a.attempted_at_ms = 1000 + d.attempts;
    a.http_status = status;
    a.error = error;
    a.duration_ms = 12;
    a.next_attempt_at_ms = next_at;
    return a;
  }
  WebhookRepository repo{db};
};

TEST_F(WebhooksTest, AddGetListAndRevoke) {
  const auto a = hook("http://lims.lab/a", {"job.state_changed", "x.y"});
  EXPECT_GT(a.id, 0);
  EXPECT_GT(a.created_at_ms, 0);
  const auto got = repo.get(a.id);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->url, "http://lims.lab/a");
  EXPECT_EQ(got->events, (std::vector<std::string>{"job.state_changed", "x.y"}));
  EXPECT_EQ(got->secret, a.secret);
  EXPECT_EQ(got->created_by, "root");
  EXPECT_FALSE(got->revoked);
  const auto b = hook("http://lims.lab/b");
  const auto c = hook("http://lims.lab/c");
  auto page = repo.list(2);
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].id, c.id);
  EXPECT_EQ(page[1].id, b.id);
  page = repo.list(2, b.id);
  ASSERT_EQ(page.size(), 1u);
  EXPECT_EQ(page[0].id, a.id);

  EXPECT_EQ(repo.revoke(b.id), WebhookRepository::Revocation::revoked);
  EXPECT_TRUE(repo.get(b.id)->revoked);
  EXPECT_GT(repo.get(b.id)->revoked_at_ms, 0);
  EXPECT_EQ(repo.revoke(b.id), WebhookRepository::Revocation::already_revoked);
  EXPECT_EQ(repo.revoke(c.id + 10), WebhookRepository::Revocation::not_found);

  WebhookRow bad;
  bad.url = "http://x/";
  bad.secret = "whsec_x";
  EXPECT_THROW(repo.add(bad), DbError) << "no event types";
  bad.events = {"two words"};
  EXPECT_THROW(repo.add(bad), DbError);
  bad.events = {"job.state_changed"};
  bad.secret = "not-a-secret";
  EXPECT_THROW(repo.add(bad), DbError) << "the schema refuses a secret without whsec_";
}

// Guards fan-out: one delivery per active webhook that receives the type, and
// the same event (by id) is never queued twice for a webhook.
TEST_F(WebhooksTest, EnqueueGoesToActiveSubscribersOnce) {
  const auto a = hook("http://lims.lab/a");
  const auto other_type = hook("http://lims.lab/b", {"something.else"});
  const auto revoked = hook("http://lims.lab/c");
  repo.revoke(revoked.id);
  EXPECT_EQ(repo.enqueue("job-1-rev-1-state_changed", "job.state_changed", R"({"n":1})", 500), 1);
  EXPECT_EQ(repo.enqueue("job-1-rev-1-state_changed", "job.state_changed", R"({"n":1})", 500), 0) << "seen before";
  const auto d = hook("http://lims.lab/d");
  EXPECT_EQ(repo.enqueue("job-1-rev-1-state_changed", "job.state_changed", R"({"n":1})", 500), 1)
      << "a webhook added later gets it, the first one not again";
  const auto due = repo.due(500, 10);
  ASSERT_EQ(due.size(), 2u);
  EXPECT_EQ(due[0].webhook_id, a.id);
  EXPECT_EQ(due[1].webhook_id, d.id);
  EXPECT_EQ(due[0].payload, R"({"n":1})");
  EXPECT_EQ(due[0].state, "pending");
  EXPECT_EQ(due[0].attempts, 0);
  EXPECT_TRUE(repo.due(499, 10).empty()) << "not due before its time";
  EXPECT_EQ(repo.next_due_at_ms(), 500);
  (void)other_type;
}

TEST_F(WebhooksTest, AttemptsMoveADeliveryOnAndAreKept) {
  const auto w = hook("http://lims.lab/a");
  repo.enqueue("e1", "job.state_changed", "{}", 100);
  repo.enqueue("e2", "job.state_changed", "{}", 200);
  auto d1 = repo.due(1000, 10).at(0);
  ASSERT_EQ(d1.event_id, "e1");
  ASSERT_TRUE(repo.record_attempt(attempt_of(d1, "HTTP 500", 5000, 500)));
  d1 = *repo.delivery(d1.id);
  EXPECT_EQ(d1.state, "pending");
  EXPECT_EQ(d1.attempts, 1);
  EXPECT_EQ(d1.next_attempt_at_ms, 5000);
  ASSERT_EQ(repo.due(1000, 10).size(), 1u) << "e1 waits for its retry";
  EXPECT_EQ(repo.next_due_at_ms(), 200);
  ASSERT_TRUE(repo.record_attempt(attempt_of(d1, "", 0, 204)));
  EXPECT_EQ(repo.delivery(d1.id)->state, "delivered");
  EXPECT_FALSE(repo.record_attempt(attempt_of(*repo.delivery(d1.id), "late", 0))) << "only a pending delivery moves";

  auto d2 = repo.due(1000, 10).at(0);
  ASSERT_TRUE(repo.record_attempt(attempt_of(d2, "connection refused", 0)));
  EXPECT_EQ(repo.delivery(d2.id)->state, "failed") << "no next attempt: given up";
  EXPECT_FALSE(repo.next_due_at_ms().has_value());

  const auto log = repo.attempts(w.id, 10);
  ASSERT_EQ(log.size(), 3u);
  EXPECT_EQ(log[0].event_id, "e2");
  EXPECT_EQ(log[0].http_status, 0) << "no HTTP answer is stored as NULL";
  EXPECT_EQ(log[0].error, "connection refused");
  EXPECT_EQ(log[1].attempt, 2);
  EXPECT_EQ(log[1].http_status, 204);
  EXPECT_EQ(log[2].attempt, 1);
  EXPECT_EQ(log[2].next_attempt_at_ms, 5000);
  EXPECT_EQ(log[2].duration_ms, 12);
  const auto older = repo.attempts(w.id, 1, log[1].id);
  ASSERT_EQ(older.size(), 1u);
  EXPECT_EQ(older[0].id, log[2].id);
  EXPECT_THROW(db->exec("UPDATE webhook_attempts SET error = ''"), DbError) << "the attempt log is append-only";
  EXPECT_THROW(db->exec("DELETE FROM webhook_attempts"), DbError);
}

TEST_F(WebhooksTest, RevokingCancelsPendingDeliveries) {
  const auto w = hook("http://lims.lab/a");
  repo.enqueue("e1", "job.state_changed", "{}", 100);
  const auto d = repo.due(1000, 10).at(0);
  repo.revoke(w.id);
  EXPECT_EQ(repo.delivery(d.id)->state, "cancelled");
  EXPECT_TRUE(repo.due(1000, 10).empty());
  EXPECT_FALSE(repo.record_attempt(attempt_of(d, "", 0, 200))) << "an attempt that lost the race is not logged";
  EXPECT_TRUE(repo.attempts(w.id, 10).empty());
  // A delivery pending for a revoked webhook (set by hand) is never due.
  db->exec("UPDATE webhook_deliveries SET state = 'pending' WHERE id = " + std::to_string(d.id));
  EXPECT_TRUE(repo.due(1000, 10).empty());
  EXPECT_FALSE(repo.next_due_at_ms().has_value());
}

class IdempotencyTest : public DbTest {
 protected:
  IdempotencyRow row(const std::string& principal, const std::string& key, std::int64_t at) {
    return IdempotencyRow{principal, key, "hash-" + key, 201, R"([["Location","/x"]])", "{\"id\":1}", at};
  }
  IdempotencyRepository repo{db};
};

TEST_F(IdempotencyTest, RowsAreFoundWithinTheWindowPerCredential) {
  repo.put(row("token:1", "k1", 1000), 0, 100);
  const auto got = repo.find("token:1", "k1", 1000);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->request_hash, "hash-k1");
  EXPECT_EQ(got->status, 201);
  EXPECT_EQ(got->headers_json, R"([["Location","/x"]])");
  EXPECT_EQ(got->body, "{\"id\":1}");
  EXPECT_FALSE(repo.find("token:1", "k1", 1001).has_value()) << "older than the window";
  EXPECT_FALSE(repo.find("token:2", "k1", 0).has_value()) << "another credential's key";
  // Storing again replaces (after the window passed, the key starts afresh).
  repo.put(row("token:1", "k1", 5000), 0, 100);
  EXPECT_EQ(repo.count(), 1);
  EXPECT_EQ(repo.find("token:1", "k1", 4000)->created_at_ms, 5000);
}

TEST_F(IdempotencyTest, OldRowsAndRowsBeyondTheBoundAreForgotten) {
  for (int i = 0; i < 5; ++i) repo.put(row("user:1", "k" + std::to_string(i), 1000 + i), 0, 100);
  EXPECT_EQ(repo.count(), 5);
  repo.put(row("user:1", "k5", 1005), 1002, 100);
  EXPECT_EQ(repo.count(), 4) << "k0 and k1 are older than the window";
  EXPECT_FALSE(repo.find("user:1", "k1", 0).has_value());
  repo.put(row("user:2", "k6", 1006), 0, 3);
  EXPECT_EQ(repo.count(), 3);
  EXPECT_FALSE(repo.find("user:1", "k2", 0).has_value()) << "the oldest went first";
  EXPECT_TRUE(repo.find("user:1", "k4", 0).has_value());
  EXPECT_TRUE(repo.find("user:2", "k6", 0).has_value());
}

}  // namespace
}  // namespace navcal::db::test
