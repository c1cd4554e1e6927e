// The admin routes through Router::handle over real services: only the role admin
// gets in; users, tokens and webhooks are created, listed by page and revoked; a
// revoked user or token is refused at once; bodies are validated strictly; every
// action is audited once.
#include <gtest/gtest.h>

#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "http_test_bench.hpp"
#include "route_calls.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/db/webhooks.hpp"
#include "navcal/server/routes.hpp"

using namespace navcal;
using server::HttpRequest;
using server::HttpResponse;
using server::Router;
using server::RouterConfig;
using nlohmann::json;

namespace {

using namespace httptest;

class AdminRoutesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    bench_ = std::make_unique<httptest::HttpBench>("admin");
    admin_ = bench_->auth->create_token("root-token", "admin");
    operator_ = bench_->auth->create_token("lims", "operator");
    reviewer_ = bench_->auth->create_token("qa", "reviewer");
    bench_->auth->create_user("chief", "chief-password", "admin");
    router_ = std::make_unique<Router>(RouterConfig{}, *bench_->service, *bench_->auth);
  }

  HttpResponse call(const HttpRequest& r) { return router_->handle(r); }
  static Headers bearer(const std::string& token) { return {{"Authorization", "Bearer " + token}}; }
  HttpResponse get(const std::string& target, const std::string& token) { return call(request("GET", target, bearer(token))); }
  HttpResponse post(const std::string& target, const std::string& token, const std::string& body = "{}") {
    Headers h = bearer(token);
    h.emplace_back("Content-Type", "application/json");
    return call(request("POST", target, std::move(h), body));
  }
  std::int64_t audited(const std::string& action, const std::string& actor) {
    auto st = bench_->db->prepare("SELECT COUNT(*) FROM audit_log WHERE action = ? AND actor = ?");
    st.bind(1, action).bind(2, actor);
    st.step();
    return st.col_int(0);
  }

  struct Session {
    Headers headers;  // Cookie and X-CSRF-Token
  };
  std::optional<Session> login(const std::string& user, const std::string& password) {
    auto r = call(request("POST", "/api/v1/auth/login", {{"Content-Type", "application/json"}},
                          json{{"username", user}, {"password", password}}.dump()));
    if (r.status != 200) return std::nullopt;
    return Session{{{"Cookie", "navcal_session=" + cookie_value(header_or_empty(r, "Set-Cookie"), "navcal_session")},
                    {"X-CSRF-Token", body_of(r)["csrf_token"].get<std::string>()}}};
  }

  std::unique_ptr<httptest::HttpBench> bench_;
  std::string admin_, operator_, reviewer_;
  std::unique_ptr<Router> router_;
};

const char* kAdminRoutes[][2] = {
    {"POST", "/api/v1/admin/users"},          {"GET", "/api/v1/admin/users"},
    {"POST", "/api/v1/admin/users/1/revoke"}, {"POST", "/api/v1/admin/tokens"},
    {"GET", "/api/v1/admin/tokens"},          {"POST", "/api/v1/admin/tokens/1/revoke"},
    {"POST", "/api/v1/admin/webhooks"},       {"GET", "/api/v1/admin/webhooks"},
    {"POST", "/api/v1/admin/webhooks/1/revoke"}, {"GET", "/api/v1/admin/webhooks/1/deliveries"},
};

}  // namespace

TEST_F(AdminRoutesTest, OnlyTheAdminRoleGetsIn) {
  const auto users_before = bench_->auth->list_users(500).size();
  for (const auto& [method, target] : kAdminRoutes) {
    for (const std::string* token : {&operator_, &reviewer_}) {
      const auto r = std::string(method) == "GET" ? get(target, *token) : post(target, *token, R"({"x":1})");
      const json p = expect_problem(r, 403);
      EXPECT_NE(p["detail"].get<std::string>().find("role admin"), std::string::npos) << target << ": " << p;
    }
    expect_problem(call(request(method, target)), 401);
  }
  EXPECT_EQ(bench_->auth->list_users(500).size(), users_before) << "no refused request created anything";

  expect_problem(get("/api/v1/admin/nothing", admin_), 404);
  expect_problem(get("/api/v1/admin/users/1", admin_), 404);
  expect_problem(get("/api/v1/admin", admin_), 404);
  auto r = call(request("DELETE", "/api/v1/admin/users", bearer(admin_)));
  expect_problem(r, 405);
  EXPECT_EQ(header_or_empty(r, "Allow"), "POST, GET, HEAD");
  r = get("/api/v1/admin/users/1/revoke", admin_);
  expect_problem(r, 405);
  EXPECT_EQ(header_or_empty(r, "Allow"), "POST");
  expect_problem(post("/api/v1/admin/users/abc/revoke", admin_), 400, "id");
  EXPECT_EQ(call(request("HEAD", "/api/v1/admin/users", bearer(admin_))).status, 200);

  // A browser session needs its CSRF token on POST, here as everywhere.
  const auto s = login("chief", "chief-password");
  ASSERT_TRUE(s);
  Headers no_csrf = {s->headers[0]};
  expect_problem(call(request("POST", "/api/v1/admin/tokens", no_csrf, R"({"name":"x","role":"operator"})")), 403,
                 "X-CSRF-Token");
  EXPECT_EQ(call(request("POST", "/api/v1/admin/tokens", s->headers, R"({"name":"x","role":"operator"})")).status, 201);
}

TEST_F(AdminRoutesTest, UsersAreCreatedListedByPageAndRevoked) {
  auto r = post("/api/v1/admin/users", admin_, R"({"username":"dora","password":"dora-password-1","role":"reviewer"})");
  ASSERT_EQ(r.status, 201) << r.body;
  const json dora = body_of(r);
  EXPECT_EQ(dora["username"], "dora");
  EXPECT_EQ(dora["role"], "reviewer");
  EXPECT_EQ(dora["revoked"], false);
  EXPECT_TRUE(dora["revoked_at"].is_null());
  EXPECT_TRUE(dora["created_at"].is_string());
  EXPECT_EQ(r.body.find("password"), std::string::npos) << "neither the password nor its hash: " << r.body;
  EXPECT_EQ(audited("user.create", "root-token"), 1) << "audited once, as done by the admin";
  ASSERT_TRUE(login("dora", "dora-password-1"));

  for (int i = 0; i < 3; ++i)
    ASSERT_EQ(post("/api/v1/admin/users", admin_,
                   json{{"username", "user" + std::to_string(i)}, {"password", "long-enough-pw"}, {"role", "operator"}}
                       .dump())
                  .status,
              201);
  r = get("/api/v1/admin/users?limit=2", admin_);
  ASSERT_EQ(r.status, 200) << r.body;
  const json page1 = body_of(r);
  ASSERT_EQ(page1["users"].size(), 2u);
  EXPECT_EQ(page1["users"][0]["username"], "user2") << "newest first";
  ASSERT_TRUE(page1["next_cursor"].is_string());
  std::vector<std::string> names;
  std::string cursor = page1["next_cursor"];
  for (const auto& u : page1["users"]) names.push_back(u["username"]);
  while (!cursor.empty()) {
    r = get("/api/v1/admin/users?limit=2&cursor=" + cursor, admin_);
    ASSERT_EQ(r.status, 200) << r.body;
    const json p = body_of(r);
    for (const auto& u : p["users"]) names.push_back(u["username"]);
    cursor = p["next_cursor"].is_string() ? p["next_cursor"].get<std::string>() : "";
    EXPECT_EQ(r.body.find("argon2"), std::string::npos) << "never the hash";
  }
  EXPECT_EQ(names, (std::vector<std::string>{"user2", "user1", "user0", "dora", "chief"}));
  expect_problem(get("/api/v1/admin/users?limit=0", admin_), 400, "limit");
  expect_problem(get("/api/v1/admin/users?limit=501", admin_), 400, "limit");
  expect_problem(get("/api/v1/admin/users?cursor=x", admin_), 400, "cursor");

  // Revoking ends the user's sessions at once and refuses their next login.
  const auto session = login("dora", "dora-password-1");
  ASSERT_TRUE(session);
  ASSERT_EQ(call(request("GET", "/api/v1/auth/me", session->headers)).status, 200);
  r = post("/api/v1/admin/users/" + std::to_string(dora["id"].get<std::int64_t>()) + "/revoke", admin_);
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r)["revoked"], true);
  EXPECT_TRUE(body_of(r)["revoked_at"].is_string());
  EXPECT_EQ(audited("user.revoke", "root-token"), 1);
  expect_problem(call(request("GET", "/api/v1/auth/me", session->headers)), 401);
  EXPECT_FALSE(login("dora", "dora-password-1")) << "a revoked user can no longer log in";
  expect_problem(post("/api/v1/admin/users/" + std::to_string(dora["id"].get<std::int64_t>()) + "/revoke", admin_),
                 409);
  expect_problem(post("/api/v1/admin/users/999999/revoke", admin_), 404);
  EXPECT_EQ(audited("user.revoke", "root-token"), 1) << "refusals are not audited as revocations";
}

TEST_F(AdminRoutesTest, NobodyRevokesThemselvesOrTheLastAdmin) {
  const auto chief = login("chief", "chief-password");
  ASSERT_TRUE(chief);
  const auto chief_id = bench_->auth->list_users(500).back().id;
  ASSERT_EQ(bench_->auth->user(chief_id)->username, "chief");
  auto self = call(request("POST", "/api/v1/admin/users/" + std::to_string(chief_id) + "/revoke", chief->headers, "{}"));
  const json p = expect_problem(self, 409);
  EXPECT_NE(p["detail"].get<std::string>().find("yourself"), std::string::npos) << p;
  // chief is the only admin user: not even another admin (a token) may revoke them.
  const json last = expect_problem(post("/api/v1/admin/users/" + std::to_string(chief_id) + "/revoke", admin_), 409);
  EXPECT_NE(last["detail"].get<std::string>().find("last admin"), std::string::npos) << last;
  ASSERT_EQ(post("/api/v1/admin/users", admin_, R"({"username":"deputy","password":"deputy-password","role":"admin"})")
                .status,
            201);
  EXPECT_EQ(post("/api/v1/admin/users/" + std::to_string(chief_id) + "/revoke", admin_).status, 200)
      << "with a second admin, the first can go";
}

TEST_F(AdminRoutesTest, UserBodiesAreValidatedStrictly) {
  const std::string u = "/api/v1/admin/users";
  expect_problem(post(u, admin_, R"({"username":"eve","password":"eve-password-1","role":"operator","admin":true})"),
                 400, "/admin");
  expect_problem(post(u, admin_, R"({"username":7,"password":"eve-password-1","role":"operator"})"), 400, "/username");
  expect_problem(post(u, admin_, R"({"password":"eve-password-1","role":"operator"})"), 400, "/username");
  expect_problem(post(u, admin_, R"({"username":"eve","role":"operator"})"), 400, "/password");
  expect_problem(post(u, admin_, R"({"username":"e v","password":"eve-password-1","role":"operator"})"), 400,
                 "/username");
  const json shortpw = expect_problem(post(u, admin_, R"({"username":"eve","password":"short-pw","role":"operator"})"),
                                      400, "/password");
  EXPECT_NE(shortpw["detail"].get<std::string>().find("12"), std::string::npos) << shortpw;
  expect_problem(post(u, admin_, R"({"username":"evelyn-smith","password":"evelyn-smith","role":"operator"})"), 400,
                 "/password");
  expect_problem(post(u, admin_, R"({"username":"eve","password":"eve-password-1","role":"root"})"), 400, "/role");
  expect_problem(post(u, admin_, R"({"username":"eve","password":"eve-password-1","role":["admin"]})"), 400, "/role");
  expect_problem(post(u, admin_, "[]"), 400);
  expect_problem(post(u, admin_, "{"), 400);
  expect_problem(post(u, admin_, R"({"username":"chief","password":"another-password","role":"operator"})"), 409,
                 "/username");
  EXPECT_EQ(audited("user.create", "root-token"), 0);
}

TEST_F(AdminRoutesTest, TokensShowTheirSecretOnceAndARevokedOneIsRefusedAtOnce) {
  auto r = post("/api/v1/admin/tokens", admin_, R"({"name":"lims-east","role":"operator"})");
  ASSERT_EQ(r.status, 201) << r.body;
  const json created = body_of(r);
  const std::string secret = created["secret"];
  EXPECT_TRUE(secret.starts_with("nvc_")) << secret;
  EXPECT_EQ(created["name"], "lims-east");
  EXPECT_EQ(created["role"], "operator");
  EXPECT_EQ(created["revoked"], false);
  EXPECT_EQ(audited("token.create", "root-token"), 1);
  ASSERT_EQ(get("/api/v1/jobs", secret).status, 200) << "the new token works";

  r = get("/api/v1/admin/tokens?limit=500", admin_);
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body.find(secret), std::string::npos) << "the list never shows a secret";
  EXPECT_EQ(r.body.find(secret.substr(4)), std::string::npos);
  EXPECT_EQ(r.body.find("hash"), std::string::npos);
  const json listing = body_of(r);
  ASSERT_EQ(listing["tokens"].size(), 4u);  // lims-east, qa, lims, root-token
  EXPECT_EQ(listing["tokens"][0]["name"], "lims-east");
  EXPECT_TRUE(listing["next_cursor"].is_null());
  r = get("/api/v1/admin/tokens?limit=2", admin_);
  const json p1 = body_of(r);
  ASSERT_EQ(p1["tokens"].size(), 2u);
  r = get("/api/v1/admin/tokens?limit=2&cursor=" + p1["next_cursor"].get<std::string>(), admin_);
  const json p2 = body_of(r);
  ASSERT_EQ(p2["tokens"].size(), 2u);
  EXPECT_LT(p2["tokens"][0]["id"].get<std::int64_t>(), p1["tokens"][1]["id"].get<std::int64_t>());

  const std::string revoke = "/api/v1/admin/tokens/" + std::to_string(created["id"].get<std::int64_t>()) + "/revoke";
  r = post(revoke, admin_);
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r)["revoked"], true);
  EXPECT_TRUE(body_of(r)["revoked_at"].is_string());
  EXPECT_EQ(audited("token.revoke", "root-token"), 1);
  expect_problem(get("/api/v1/jobs", secret), 401);
  expect_problem(post(revoke, admin_), 409);
  expect_problem(post("/api/v1/admin/tokens/424242/revoke", admin_), 404);

  expect_problem(post("/api/v1/admin/tokens", admin_, R"({"name":"","role":"operator"})"), 400, "/name");
  expect_problem(post("/api/v1/admin/tokens", admin_, R"({"name":"x","role":"god"})"), 400, "/role");
  expect_problem(post("/api/v1/admin/tokens", admin_, R"({"name":"x","role":"operator","expires":1})"), 400,
                 "/expires");
  expect_problem(post("/api/v1/admin/tokens", admin_, R"({"role":"operator"})"), 400, "/name");
  EXPECT_EQ(audited("token.create", "root-token"), 1);
}

TEST_F(AdminRoutesTest, WebhooksAreCreatedWithASecretListedAndRevoked) {
  auto r = post("/api/v1/admin/webhooks", admin_, R"({"url":"https://lims.example/hooks"})");
  const json https = expect_problem(r, 400, "/url");
  EXPECT_NE(https["detail"].get<std::string>().find("TLS"), std::string::npos) << https;

  r = post("/api/v1/admin/webhooks", admin_,
           R"({"url":"http://lims.example:8081/hooks","description":"LIMS east","events":["job.state_changed"]})");
  ASSERT_EQ(r.status, 201) << r.body;
  const json a = body_of(r);
  EXPECT_TRUE(a["secret"].get<std::string>().starts_with("whsec_")) << a;
  EXPECT_EQ(a["url"], "http://lims.example:8081/hooks");
  EXPECT_EQ(a["description"], "LIMS east");
  EXPECT_EQ(a["events"], json({"job.state_changed"}));
  EXPECT_EQ(a["created_by"], "root-token");
  EXPECT_EQ(audited("webhook.create", "root-token"), 1);
  r = post("/api/v1/admin/webhooks", admin_, R"({"url":"http://10.0.0.9/h"})");
  ASSERT_EQ(r.status, 201) << r.body;
  const json b = body_of(r);
  EXPECT_EQ(b["events"], json({"job.state_changed"})) << "every event type when none is named";
  EXPECT_EQ(b["description"], "");

  r = get("/api/v1/admin/webhooks?limit=1", admin_);
  ASSERT_EQ(r.status, 200);
  const json p1 = body_of(r);
  ASSERT_EQ(p1["webhooks"].size(), 1u);
  EXPECT_EQ(p1["webhooks"][0]["id"], b["id"]);
  EXPECT_FALSE(p1["webhooks"][0].contains("secret")) << "the secret is shown at creation only";
  r = get("/api/v1/admin/webhooks?limit=1&cursor=" + p1["next_cursor"].get<std::string>(), admin_);
  const json p2 = body_of(r);
  ASSERT_EQ(p2["webhooks"].size(), 1u);
  EXPECT_EQ(p2["webhooks"][0]["id"], a["id"]);
  EXPECT_TRUE(p2["next_cursor"].is_null());
  EXPECT_EQ(get("/api/v1/admin/webhooks", admin_).body.find("whsec_"), std::string::npos);

  const std::string revoke = "/api/v1/admin/webhooks/" + std::to_string(a["id"].get<std::int64_t>()) + "/revoke";
  r = post(revoke, admin_);
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r)["revoked"], true);
  EXPECT_EQ(audited("webhook.revoke", "root-token"), 1);
  expect_problem(post(revoke, admin_), 409);
  expect_problem(post("/api/v1/admin/webhooks/777/revoke", admin_), 404);
  EXPECT_EQ(audited("webhook.revoke", "root-token"), 1);

  const std::string w = "/api/v1/admin/webhooks";
  expect_problem(post(w, admin_, R"({})"), 400, "/url");
  expect_problem(post(w, admin_, R"({"url":5})"), 400, "/url");
  expect_problem(post(w, admin_, R"({"url":"ftp://x/"})"), 400, "/url");
  expect_problem(post(w, admin_, R"({"url":"http://x/","secret":"mine"})"), 400, "/secret");
  expect_problem(post(w, admin_, R"({"url":"http://x/","description":1})"), 400, "/description");
  expect_problem(post(w, admin_, R"({"url":"http://x/","description":")" + std::string(501, 'd') + "\"}"), 400,
                 "/description");
  expect_problem(post(w, admin_, R"({"url":"http://x/","events":"job.state_changed"})"), 400, "/events");
  expect_problem(post(w, admin_, R"({"url":"http://x/","events":[]})"), 400, "/events");
  expect_problem(post(w, admin_, R"({"url":"http://x/","events":["job.state_changed","job.deleted"]})"), 400,
                 "/events/1");
  expect_problem(post(w, admin_, R"({"url":"http://x/","events":["job.state_changed","job.state_changed"]})"), 400,
                 "/events/1");
  expect_problem(post(w, admin_, R"({"url":"http://x/","events":[3]})"), 400, "/events/0");
  EXPECT_EQ(audited("webhook.create", "root-token"), 2);
}

TEST_F(AdminRoutesTest, DeliveryAttemptsAreListedByPage) {
  const auto r = post("/api/v1/admin/webhooks", admin_, R"({"url":"http://127.0.0.1:9/h"})");
  ASSERT_EQ(r.status, 201);
  const std::int64_t id = body_of(r)["id"];
  db::WebhookRepository repo(bench_->db);
  // Attempts as the dispatcher logs them, here without a network.
  repo.enqueue("e1", "job.state_changed", "{}", 0);
  auto d = repo.due(std::numeric_limits<std::int64_t>::max(), 10).at(0);
  for (int n = 1; n <= 3; ++n) {
    db::WebhookAttemptRow a;
    a.delivery_id = d.id;
    a.webhook_id = id;
    a.event_id = "e1";
    a.event_type = "job.state_changed";
    a.attempt = n;
    a.attempted_at_ms = 1'700'000'000'000 + n;
    a.http_status = n < 3 ? 500 : 204;
    a.error = n < 3 ? "the receiver answered 500" : "";
    a.next_attempt_at_ms = n < 3 ? 1'700'000'005'000 : 0;
    ASSERT_TRUE(repo.record_attempt(a));
  }
  const std::string base = "/api/v1/admin/webhooks/" + std::to_string(id) + "/deliveries";
  auto page = body_of(get(base + "?limit=2", admin_));
  ASSERT_EQ(page["deliveries"].size(), 2u) << page;
  EXPECT_EQ(page["deliveries"][0]["attempt"], 3);
  EXPECT_EQ(page["deliveries"][0]["outcome"], "delivered");
  EXPECT_EQ(page["deliveries"][1]["outcome"], "failed");
  EXPECT_EQ(page["deliveries"][1]["attempted_at"], "2023-11-14T22:13:20.002Z");
  page = body_of(get(base + "?limit=2&cursor=" + page["next_cursor"].get<std::string>(), admin_));
  ASSERT_EQ(page["deliveries"].size(), 1u);
  EXPECT_EQ(page["deliveries"][0]["attempt"], 1);
  EXPECT_TRUE(page["next_cursor"].is_null());
  expect_problem(get("/api/v1/admin/webhooks/9999/deliveries", admin_), 404);
}
