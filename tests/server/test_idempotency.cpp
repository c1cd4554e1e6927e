// Idempotency-Key replays kept in the database: a new Router and Auth over the
// same file (as after a restart) replay what the first one answered.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "http_test_bench.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/routes.hpp"
#include "route_calls.hpp"

using namespace navcal;
using namespace navcal::httptest;
using server::Router;
using server::RouterConfig;
using nlohmann::json;

namespace {

class IdempotencyKeyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    bench_ = std::make_unique<HttpBench>("idempotency");
    operator_ = bench_->auth->create_token("lims", "operator");
    router_ = std::make_unique<Router>(RouterConfig{}, *bench_->service, *bench_->auth);
  }
  server::HttpResponse call(const server::HttpRequest& r) { return router_->handle(r); }
  static Headers bearer(const std::string& token) { return {{"Authorization", "Bearer " + token}}; }

  std::unique_ptr<HttpBench> bench_;
  std::string operator_;
  std::unique_ptr<Router> router_;
};

}  // namespace

// Guards persisted Idempotency-Key: after the database is opened again by a new
// Router and Auth (as after a restart), a retry replays the stored response.
TEST_F(IdempotencyKeyTest, ReplaysAfterTheDatabaseIsOpenedAgain) {
  Headers h = bearer(operator_);
  h.emplace_back("Idempotency-Key", "order-4711");
  h.emplace_back("Content-Type", "application/json");
  const auto first = call(request("POST", "/api/v1/jobs", h, httptest::kSmallJob));
  ASSERT_EQ(first.status, 201) << first.body;
  const auto jobs_after_first = db::JobRepository(bench_->db).list(500).size();
  router_.reset();

  auto reopened = db::Database::open(bench_->db->path());
  server::Auth auth(reopened);
  Router router(RouterConfig{}, *bench_->service, auth);
  const auto again = router.handle(request("POST", "/api/v1/jobs", h, json::parse(httptest::kSmallJob).dump(2)));
  EXPECT_EQ(again.status, 201) << again.body;
  EXPECT_EQ(again.body, first.body);
  EXPECT_EQ(header_or_empty(again, "Location"), header_or_empty(first, "Location"));
  EXPECT_EQ(header_or_empty(again, "Content-Type"), "application/json");
  EXPECT_EQ(header_or_empty(again, "Idempotency-Replayed"), "true");
  EXPECT_EQ(db::JobRepository(reopened).list(500).size(), jobs_after_first) << "nothing was created twice";
  expect_problem(router.handle(request("POST", "/api/v1/jobs", h, R"({"station":"virtual-1","items":["scale_factor"]})")),
                 422, "Idempotency-Key");
  // Keys are per credential, not per name: another token named "lims" too, with
  // the same key, sends another request.
  Headers other = bearer(auth.create_token("lims", "operator"));
  other.emplace_back("Idempotency-Key", "order-4711");
  other.emplace_back("Content-Type", "application/json");
  const auto theirs = router.handle(request("POST", "/api/v1/jobs", other, httptest::kSmallJob));
  ASSERT_EQ(theirs.status, 201) << theirs.body;
  EXPECT_NE(body_of(theirs)["id"], body_of(first)["id"]);
  EXPECT_FALSE(theirs.header("Idempotency-Replayed"));
}

// Guards the bound: beyond idempotency_max_entries the oldest key is forgotten,
// and a retry with it is a new request.
TEST_F(IdempotencyKeyTest, BeyondTheBoundTheOldestKeyIsForgotten) {
  RouterConfig cfg;
  cfg.idempotency_max_entries = 2;
  Router router(cfg, *bench_->service, *bench_->auth);
  auto post = [&](const std::string& key) {
    Headers h = bearer(operator_);
    h.emplace_back("Idempotency-Key", key);
    h.emplace_back("Content-Type", "application/json");
    return router.handle(request("POST", "/api/v1/jobs", h, httptest::kSmallJob));
  };
  const auto a = post("key-a");
  ASSERT_EQ(a.status, 201) << a.body;
  ASSERT_EQ(post("key-b").status, 201);
  EXPECT_EQ(header_or_empty(post("key-a"), "Idempotency-Replayed"), "true") << "two keys fit";
  ASSERT_EQ(post("key-c").status, 201);
  const auto again = post("key-a");
  ASSERT_EQ(again.status, 201) << again.body;
  EXPECT_FALSE(again.header("Idempotency-Replayed")) << "key-a was the oldest: forgotten for key-c";
  EXPECT_NE(body_of(again)["id"], body_of(a)["id"]);
  EXPECT_EQ(header_or_empty(post("key-c"), "Idempotency-Replayed"), "true");
}
