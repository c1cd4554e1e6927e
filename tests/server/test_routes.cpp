// Router::handle called directly (no sockets) over real services: the job service
// with the virtual station, Auth on a SQLite file. Covers authentication (bearer
// tokens, session cookies with CSRF), the job routes' validation and problem+json
// answers, Idempotency-Key, the body cap, and static files from a temporary web root.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "http_test_bench.hpp"
#include "route_calls.hpp"
#include "navcal/server/routes.hpp"
#include "navcal/server/version.hpp"

namespace fs = std::filesystem;
using namespace navcal;
using server::HttpRequest;
using server::HttpResponse;
using server::Router;
using server::RouterConfig;
using nlohmann::json;

namespace {

using namespace httptest;

class RoutesTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    bench_ = new httptest::HttpBench("routes");
    token_ = new std::string(bench_->auth->create_token("lims", "operator"));
    other_token_ = new std::string(bench_->auth->create_token("lims-2", "admin"));
    bench_->auth->create_user("alice", "alice-password", "operator");
  }
  static void TearDownTestSuite() {
    delete token_;
    delete other_token_;
    delete bench_;
    bench_ = nullptr;
  }

  void SetUp() override { router_ = std::make_unique<Router>(RouterConfig{}, *bench_->service, *bench_->auth); }

  HttpResponse call(const HttpRequest& r) { return router_->handle(r); }
  HttpResponse get(const std::string& target, Headers h = {}) { return call(request("GET", target, std::move(h))); }
  static Headers bearer(const std::string& token) { return {{"Authorization", "Bearer " + token}}; }
  static Headers bearer() { return bearer(*token_); }
  HttpResponse post_job(const std::string& body, Headers h) {
    h.emplace_back("Content-Type", "application/json");
    return call(request("POST", "/api/v1/jobs", std::move(h), body));
  }
  static std::size_t job_count() { return bench_->service->list(500, "")["jobs"].size(); }

  struct Session {
    std::string cookie;  // "navcal_session=…"
    std::string csrf;
  };
  Session login() {
    auto r = call(request("POST", "/api/v1/auth/login", {{"Content-Type", "application/json"}},
                          R"({"username":"alice","password":"alice-password"})"));
    EXPECT_EQ(r.status, 200) << r.body;
    const std::string sc = header_or_empty(r, "Set-Cookie");
    return {"navcal_session=" + cookie_value(sc, "navcal_session"), body_of(r).value("csrf_token", std::string())};
  }

  static httptest::HttpBench* bench_;
  static std::string* token_;
  static std::string* other_token_;
  std::unique_ptr<Router> router_;
};

httptest::HttpBench* RoutesTest::bench_ = nullptr;
std::string* RoutesTest::token_ = nullptr;
std::string* RoutesTest::other_token_ = nullptr;

}  // namespace

TEST_F(RoutesTest, HealthNeedsNoCredentials) {
  const auto r = get("/api/v1/health");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(header_or_empty(r, "Content-Type"), "application/json");
  EXPECT_EQ(header_or_empty(r, "Cache-Control"), "no-store");
  EXPECT_EQ(header_or_empty(r, "X-Content-Type-Options"), "nosniff");
  const json j = body_of(r);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["version"], std::string(server::version()));
  EXPECT_EQ(call(request("HEAD", "/api/v1/health")).status, 200);
  expect_problem(call(request("POST", "/api/v1/health", {}, "{}")), 405);
}

TEST_F(RoutesTest, EveryOtherRouteNeedsCredentials) {
  const std::pair<const char*, const char*> routes[] = {
      {"GET", "/api/v1/openapi.yaml"}, {"GET", "/api/v1/auth/me"},          {"POST", "/api/v1/auth/logout"},
      {"GET", "/api/v1/stations"},     {"GET", "/api/v1/stations/virtual-1"}, {"GET", "/api/v1/jobs"},
      {"GET", "/api/v1/jobs?limit=5"}, {"POST", "/api/v1/jobs"},            {"GET", "/api/v1/jobs/1"},
      {"HEAD", "/api/v1/jobs/1"},      {"GET", "/api/v1/jobs/1/results"},   {"POST", "/api/v1/jobs/1/cancel"},
      {"GET", "/api/v1/ws"},           {"GET", "/api/v1/customers"},        {"POST", "/api/v1/standards"},
      {"PATCH", "/api/v1/terminals/1"},
  };
  const auto jobs_before = job_count();
  for (const auto& [method, target] : routes) {
    SCOPED_TRACE(std::string(method) + " " + target);
    const std::string body = std::string(method) == "POST" ? httptest::kSmallJob : "";
    const auto r = call(request(method, target, {{"Content-Type", "application/json"}}, body));
    expect_problem(r, 401);
    EXPECT_EQ(header_or_empty(r, "WWW-Authenticate"), "Bearer");
    EXPECT_EQ(header_or_empty(r, "Cache-Control"), "no-store");
  }
  EXPECT_EQ(job_count(), jobs_before) << "an unauthenticated POST created a job";

  // Wrong credentials are refused the same way.
  auto r = get("/api/v1/jobs", bearer("nvc_" + std::string(43, 'x')));
  expect_problem(r, 401);
  EXPECT_EQ(header_or_empty(r, "WWW-Authenticate"), "Bearer error=\"invalid_token\"");
  expect_problem(get("/api/v1/jobs", {{"Authorization", "Basic YWxpY2U6YWxpY2UtcGFzc3dvcmQ="}}), 401);
  expect_problem(get("/api/v1/jobs", {{"Authorization", "Bearer"}}), 401);
  expect_problem(get("/api/v1/jobs", {{"Authorization", *token_}}), 401);
  r = get("/api/v1/jobs", {{"Cookie", "navcal_session=" + std::string(43, 'q')}});
  expect_problem(r, 401);
  const std::string clear = header_or_empty(r, "Set-Cookie");
  EXPECT_TRUE(clear.starts_with("navcal_session=;")) << clear;
  EXPECT_NE(clear.find("Max-Age=0"), std::string::npos) << clear;
  // A cookie of another name is no session.
  expect_problem(get("/api/v1/jobs", {{"Cookie", "other=" + *token_}}), 401);
}

TEST_F(RoutesTest, BearerTokenWorks) {
  auto r = get("/api/v1/stations", bearer());
  ASSERT_EQ(r.status, 200) << r.body;
  const json st = body_of(r);
  ASSERT_EQ(st["stations"].size(), 1u);
  EXPECT_EQ(st["stations"][0]["id"], "virtual-1");

  // An unknown token's answer names the commands that exist for a new one.
  const json unknown = expect_problem(get("/api/v1/stations", bearer("not-a-token")), 401);
  EXPECT_NE(unknown["detail"].get<std::string>().find("navcal token create"), std::string::npos) << unknown.dump();
  EXPECT_NE(unknown["detail"].get<std::string>().find("/api/v1/admin/tokens"), std::string::npos) << unknown.dump();

  r = get("/api/v1/auth/me", {{"authorization", "bearer " + *token_}});  // case-insensitive
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r), (json{{"token", {{"name", "lims"}, {"role", "operator"}}}}));

  r = get("/api/v1/stations/virtual-1", bearer());
  ASSERT_EQ(r.status, 200) << r.body;
  {
    const json st1 = body_of(r);
    EXPECT_EQ(st1["kind"], "virtual");
    ASSERT_TRUE(st1["devices"].is_array()) << st1.dump();
    ASSERT_GE(st1["devices"].size(), 2u) << st1.dump();
    EXPECT_EQ(st1["devices"][0]["kind"], "turntable");
    EXPECT_EQ(st1["devices"][0]["protocol"], "caltt-3");
    EXPECT_TRUE(st1["devices"][0]["endpoint"].get<std::string>().starts_with("127.0.0.1:")) << st1.dump();
    // Every device of the virtual station is listed with its protocol and endpoint.
    std::set<std::string> protocols;
    for (const json& d : st1["devices"]) {
      protocols.insert(d["kind"].get<std::string>() + "/" + d["protocol"].get<std::string>());
      EXPECT_TRUE(d["endpoint"].get<std::string>().starts_with("127.0.0.1:")) << d.dump();
    }
    for (const char* p : {"terminal/gtimu-tcp", "terminal/ncsdk-tcp", "simulator/gsim-1", "simulator/gsim-imu-tcp"})
      EXPECT_TRUE(protocols.count(p)) << p << " missing from " << st1["devices"].dump();
    // The terminal's navigation settings are part of its published truth.
    const json& vt = st1["validation_truth"]["terminal"];
    EXPECT_TRUE(vt["filter_imu"]["gyro"].is_object()) << vt.dump();
    EXPECT_EQ(vt["lever_arm_m"].size(), 3u) << vt.dump();
    EXPECT_EQ(vt["height_hold_sigma_m"], 5.0) << vt.dump();
  }
  expect_problem(get("/api/v1/stations/bench-9", bearer()), 404);

  r = get("/api/v1/openapi.yaml", bearer());
  ASSERT_EQ(r.status, 200);
  EXPECT_TRUE(header_or_empty(r, "Content-Type").starts_with("application/yaml"));
  EXPECT_NE(r.body.find("openapi: 3.1"), std::string::npos);
  EXPECT_NE(r.body.find("/jobs"), std::string::npos);

  // Plain GET on the WebSocket endpoint: the client must upgrade.
  r = get("/api/v1/ws", bearer());
  expect_problem(r, 426);
  EXPECT_EQ(header_or_empty(r, "Upgrade"), "websocket");

  expect_problem(get("/api/v1/nothing", bearer()), 404);
  expect_problem(get("/api/v2/jobs", bearer()), 404);
  expect_problem(get("/api/v1", bearer()), 404);
  r = call(request("DELETE", "/api/v1/jobs", bearer()));
  expect_problem(r, 405);
  EXPECT_EQ(header_or_empty(r, "Allow"), "GET, HEAD, POST");
}

TEST_F(RoutesTest, LoginValidation) {
  const Headers ct = {{"Content-Type", "application/json"}};
  auto r = call(request("POST", "/api/v1/auth/login", ct, R"({"username":"alice","password":"wrong-password"})"));
  expect_problem(r, 401);
  EXPECT_FALSE(r.header("Set-Cookie"));
  expect_problem(call(request("POST", "/api/v1/auth/login", ct, R"({"username":"nobody","password":"x"})")), 401);
  expect_problem(call(request("POST", "/api/v1/auth/login", ct, R"({"password":"alice-password"})")), 400,
                 "/username");
  expect_problem(call(request("POST", "/api/v1/auth/login", ct, R"({"username":"alice","password":7})")), 400,
                 "/password");
  expect_problem(call(request("POST", "/api/v1/auth/login", ct, R"({"username":"alice",)")), 400);
  expect_problem(call(request("POST", "/api/v1/auth/login", ct, "")), 400);
  // A cross-site login form is refused before the password is checked.
  Headers cross = ct;
  cross.emplace_back("Host", "navcal.lab:8080");
  cross.emplace_back("Origin", "https://evil.example");
  expect_problem(
      call(request("POST", "/api/v1/auth/login", cross, R"({"username":"alice","password":"alice-password"})")), 403,
      "Origin");
}

// Guards browser sessions: the cookie's attributes, and that an unsafe method with a
// cookie needs the session's X-CSRF-Token (and a same-origin Origin, when sent).
TEST_F(RoutesTest, SessionCookieNeedsCsrfForUnsafeMethods) {
  auto r = call(request("POST", "/api/v1/auth/login", {{"Content-Type", "application/json"}, {"Host", "lab:8080"},
                                                       {"Origin", "http://lab:8080"}},
                        R"({"username":"alice","password":"alice-password"})"));
  ASSERT_EQ(r.status, 200) << r.body;
  const std::string set_cookie = header_or_empty(r, "Set-Cookie");
  const std::string value = cookie_value(set_cookie, "navcal_session");
  EXPECT_EQ(value.size(), 43u) << set_cookie;
  for (const char* attr : {"; HttpOnly", "; SameSite=Strict", "; Path=/", "; Max-Age=43200"})
    EXPECT_NE(set_cookie.find(attr), std::string::npos) << attr << " in " << set_cookie;
  EXPECT_EQ(set_cookie.find("Secure"), std::string::npos) << "plain HTTP: no Secure";
  const json login = body_of(r);
  EXPECT_EQ(login["user"], (json{{"username", "alice"}, {"role", "operator"}}));
  const std::string csrf = login["csrf_token"];
  EXPECT_EQ(csrf.size(), 43u);
  EXPECT_EQ(r.body.find(value), std::string::npos) << "the session id is only in the HttpOnly cookie";

  const std::string cookie = "theme=dark; navcal_session=" + value + "; other=1";
  r = get("/api/v1/auth/me", {{"Cookie", cookie}});
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r)["csrf_token"], csrf);
  EXPECT_EQ(get("/api/v1/jobs", {{"Cookie", cookie}}).status, 200) << "safe methods need no CSRF token";

  const auto jobs_before = job_count();
  expect_problem(post_job(httptest::kSmallJob, {{"Cookie", cookie}}), 403, "X-CSRF-Token");
  expect_problem(post_job(httptest::kSmallJob, {{"Cookie", cookie}, {"X-CSRF-Token", csrf.substr(1) + "x"}}), 403,
                 "X-CSRF-Token");
  expect_problem(post_job(httptest::kSmallJob, {{"Cookie", cookie}, {"X-CSRF-Token", ""}}), 403, "X-CSRF-Token");
  expect_problem(post_job(httptest::kSmallJob, {{"Cookie", cookie},
                                               {"X-CSRF-Token", csrf},
                                               {"Host", "lab:8080"},
                                               {"Origin", "http://evil.example"}}),
                 403, "Origin");
  EXPECT_EQ(job_count(), jobs_before);

  r = post_job(httptest::kSmallJob, {{"Cookie", cookie}, {"X-CSRF-Token", csrf}, {"Host", "lab:8080"},
                                    {"Origin", "http://lab:8080"}});
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(body_of(r)["created_by"], "alice");
  EXPECT_EQ(job_count(), jobs_before + 1);

  // Logout is unsafe too; afterwards the cookie is worthless.
  expect_problem(call(request("POST", "/api/v1/auth/logout", {{"Cookie", cookie}})), 403, "X-CSRF-Token");
  r = call(request("POST", "/api/v1/auth/logout", {{"Cookie", cookie}, {"X-CSRF-Token", csrf}}));
  EXPECT_EQ(r.status, 204) << r.body;
  EXPECT_TRUE(header_or_empty(r, "Set-Cookie").starts_with("navcal_session=;"));
  expect_problem(get("/api/v1/auth/me", {{"Cookie", cookie}}), 401);
}

TEST_F(RoutesTest, SecureCookieBehindTlsProxy) {
  auto r = call(request("POST", "/api/v1/auth/login",
                        {{"Content-Type", "application/json"}, {"X-Forwarded-Proto", "https"}},
                        R"({"username":"alice","password":"alice-password"})"));
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_NE(header_or_empty(r, "Set-Cookie").find("; Secure"), std::string::npos);
}

// Guards the job validation as a client sees it: status, problem+json and the field.
TEST_F(RoutesTest, CreateJobValidation) {
  const auto before = job_count();
  auto j = expect_problem(post_job(R"({"station":"virtual-1","items":["scale_factor"])", bearer()), 400);
  EXPECT_NE(j["detail"].get<std::string>().find("malformed JSON"), std::string::npos) << j;
  expect_problem(post_job("", bearer()), 400);
  expect_problem(post_job(R"(["virtual-1"])", bearer()), 400);
  expect_problem(post_job(R"({"station":3,"items":["scale_factor"]})", bearer()), 400, "/station");
  expect_problem(post_job(R"({"station":"virtual-1","items":"scale_factor"})", bearer()), 400, "/items");
  expect_problem(post_job(R"({"station":"virtual-1","items":[7]})", bearer()), 400, "/items/0");
  expect_problem(
      post_job(R"({"station":"virtual-1","items":["scale_factor"],"params":{"scale_factor":{"rates_dps":"fast"}}})",
               bearer()),
      400, "/params/scale_factor/rates_dps");
  expect_problem(post_job(R"({"station":"virtual-1","items":["scale_factor"],"colour":"red"})", bearer()), 400,
                 "/colour");

  j = expect_problem(post_job(R"({"station":"bench-9","items":["scale_factor"]})", bearer()), 404, "/station");
  EXPECT_NE(j["detail"].get<std::string>().find("virtual-1"), std::string::npos) << "names the stations there are";
  EXPECT_EQ(j["instance"], "/api/v1/jobs");

  j = expect_problem(post_job(R"({"station":"virtual-1","items":["warp_drive"]})", bearer()), 400);
  EXPECT_NE(j.value("field", std::string()).find("items"), std::string::npos) << j;
  EXPECT_NE(j["detail"].get<std::string>().find("warp_drive"), std::string::npos) << j;

  j = expect_problem(
      post_job(R"({"station":"virtual-1","items":["scale_factor"],"params":{"scale_factor":{"rates_dps":[10,500]}}})",
               bearer()),
      400, "/params/scale_factor/rates_dps/1");
  EXPECT_NE(j["detail"].get<std::string>().find("400"), std::string::npos) << "states the table's limit: " << j;

  // Invalid UTF-8 echoed back must not turn the 400 into a 500.
  expect_problem(post_job("{\"station\":\"virtual-1\",\"items\":[\"\xff\xfe\"]}", bearer()), 400);
  EXPECT_EQ(job_count(), before) << "no refused request created a job";
}

// Regression: a body nested 100,000 deep (600 kB, under the body cap) overflowed the
// stack in the recursive copy of the job request, and under an unknown key with an
// Idempotency-Key in the canonical-body dump before any validation; a number beyond
// a double gave 500. Each is now a 400 that says what was wrong, and no job is made.
TEST_F(RoutesTest, HostileJsonIsRefusedNotACrash) {
  const auto before = job_count();
  const std::size_t deep = 100'000;
  std::string nested_objects;
  for (std::size_t i = 0; i < deep; ++i) nested_objects += R"({"a":)";
  nested_objects += "1";
  nested_objects.append(deep, '}');
  auto j = expect_problem(
      post_job(R"({"station":"virtual-1","items":["scale_factor"],"params":{"scale_factor":)" + nested_objects + "}}",
               bearer()),
      400);
  EXPECT_NE(j["detail"].get<std::string>().find("nested more than 32 levels"), std::string::npos) << j;

  Headers h = bearer();
  h.emplace_back("Idempotency-Key", "deep-array");
  const std::string nested_arrays = std::string(deep, '[') + std::string(deep, ']');
  j = expect_problem(post_job(R"({"station":"virtual-1","items":["scale_factor"],"x":)" + nested_arrays + "}", h), 400);
  EXPECT_NE(j["detail"].get<std::string>().find("nested"), std::string::npos) << j;

  // Brackets inside strings are text, not nesting: this is an ordinary unknown key.
  expect_problem(post_job(R"({"station":"virtual-1","items":["scale_factor"],"x":")" + std::string(1000, '[') + "\"}",
                          bearer()),
                 400, "/x");

  const Headers ct = {{"Content-Type", "application/json"}};
  j = expect_problem(call(request("POST", "/api/v1/auth/login", ct, R"({"username":"a","password":"b","n":1e400})")), 400);
  EXPECT_NE(j["detail"].get<std::string>().find("beyond the range of a double"), std::string::npos) << j;
  j = expect_problem(
      post_job(R"({"station":"virtual-1","items":["scale_factor"],"params":{"scale_factor":{"rates_dps":[1e400]}}})",
               bearer()),
      400);
  EXPECT_NE(j["detail"].get<std::string>().find("1e400"), std::string::npos) << j;
  EXPECT_EQ(job_count(), before) << "no refused request created a job";
  // The router still answers.
  EXPECT_EQ(get("/api/v1/health").status, 200);
}

TEST_F(RoutesTest, CreateGetAndResults) {
  auto r = post_job(httptest::kSmallJob, bearer());
  ASSERT_EQ(r.status, 201) << r.body;
  const json created = body_of(r);
  ASSERT_TRUE(created["id"].is_number_integer()) << created;
  const std::int64_t id = created["id"];
  EXPECT_EQ(created["state"], "queued");
  EXPECT_EQ(created["station"], "virtual-1");
  EXPECT_EQ(created["created_by"], "lims");
  EXPECT_EQ(created["params"]["scale_factor"]["rates_dps"], json({10, 20}));
  EXPECT_EQ(created["params"]["scale_factor"]["accel_dps2"], 50) << "defaults are filled in";
  EXPECT_EQ(header_or_empty(r, "Location"), "/api/v1/jobs/" + std::to_string(id));
  EXPECT_EQ(header_or_empty(r, "Content-Type"), "application/json");

  r = get("/api/v1/jobs/" + std::to_string(id), bearer());
  ASSERT_EQ(r.status, 200) << r.body;
  const json got = body_of(r);
  EXPECT_EQ(got["id"], id);
  EXPECT_EQ(got["items"], json({"scale_factor"}));
  EXPECT_EQ(call(request("HEAD", "/api/v1/jobs/" + std::to_string(id), bearer())).status, 200);

  r = get("/api/v1/jobs/" + std::to_string(id) + "/results", bearer());
  ASSERT_EQ(r.status, 200) << r.body;
  const json res = body_of(r);
  EXPECT_EQ(res["job_id"], id);
  EXPECT_TRUE(res["results"].is_array());

  r = get("/api/v1/jobs/" + std::to_string(id) + "/record.csv", bearer());
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_TRUE(header_or_empty(r, "Content-Type").starts_with("text/csv"));
  EXPECT_NE(header_or_empty(r, "Content-Disposition").find("navcal-job-" + std::to_string(id) + "-record.csv"),
            std::string::npos);
  EXPECT_TRUE(r.body.starts_with("time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps")) << r.body.substr(0, 200);

  r = get("/api/v1/jobs", bearer());
  ASSERT_EQ(r.status, 200);
  bool listed = false;
  const json listing = body_of(r);
  for (const auto& j : listing["jobs"]) listed = listed || j["id"] == id;
  EXPECT_TRUE(listed);

  // A second job, so a page of one has a cursor leading to the next.
  ASSERT_EQ(post_job(httptest::kSmallJob, bearer()).status, 201);
  r = get("/api/v1/jobs?limit=1", bearer());
  ASSERT_EQ(r.status, 200);
  const json page = body_of(r);
  ASSERT_EQ(page["jobs"].size(), 1u);
  ASSERT_TRUE(page["next_cursor"].is_string()) << page;
  r = get("/api/v1/jobs?limit=1&cursor=" + page["next_cursor"].get<std::string>(), bearer());
  ASSERT_EQ(r.status, 200) << r.body;
  ASSERT_EQ(body_of(r)["jobs"].size(), 1u);
  EXPECT_LT(body_of(r)["jobs"][0]["id"].get<std::int64_t>(), page["jobs"][0]["id"].get<std::int64_t>());
  expect_problem(get("/api/v1/jobs?limit=0", bearer()), 400, "limit");
  expect_problem(get("/api/v1/jobs?limit=ten", bearer()), 400, "limit");
  expect_problem(get("/api/v1/jobs?cursor=abc", bearer()), 400, "cursor");

  expect_problem(get("/api/v1/jobs/abc", bearer()), 400, "id");
  expect_problem(get("/api/v1/jobs/0", bearer()), 400, "id");
  expect_problem(get("/api/v1/jobs/-3/results", bearer()), 400, "id");
  expect_problem(get("/api/v1/jobs/99999999", bearer()), 404);
  expect_problem(get("/api/v1/jobs/99999999/results", bearer()), 404);
  expect_problem(get("/api/v1/jobs/99999999/record.csv", bearer()), 404);
  expect_problem(get("/api/v1/jobs/1/record.csv", {}), 401);

  // Cancel: 200 with the job while it is queued or running; 409 only once it has ended.
  r = call(request("POST", "/api/v1/jobs/" + std::to_string(id) + "/cancel", bearer()));
  if (r.status == 409) {
    const std::string state = body_of(get("/api/v1/jobs/" + std::to_string(id), bearer()))["state"];
    EXPECT_TRUE(state != "queued" && state != "running") << state;
  } else {
    ASSERT_EQ(r.status, 200) << r.body;
    EXPECT_EQ(body_of(r)["id"], id);
  }
  expect_problem(call(request("GET", "/api/v1/jobs/" + std::to_string(id) + "/cancel", bearer())), 405);
}

// The operator's prompts over HTTP: listed, answered once with one of the
// choices, every malformed answer refused with the field named.
TEST_F(RoutesTest, PromptsAreListedAndAnsweredOnce) {
  // The station runs one job at a time at 1×: end the other tests' jobs first.
  for (const json jobs = bench_->service->list(500, "")["jobs"]; const auto& j : jobs)
    if (j["state"] == "queued" || j["state"] == "running") bench_->service->cancel(j["id"], "tester");
  auto r = post_job(R"({"station": "virtual-1", "items": ["appearance"], "priority": 9})", bearer());
  ASSERT_EQ(r.status, 201) << r.body;
  const std::string base = "/api/v1/jobs/" + std::to_string(body_of(r)["id"].get<std::int64_t>());
  json open;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (open.is_null() && std::chrono::steady_clock::now() < deadline) {
    r = get(base + "/prompts", bearer());
    ASSERT_EQ(r.status, 200) << r.body;
    const json prompts = body_of(r)["prompts"];
    for (const auto& p : prompts)
      if (!p["answered"].get<bool>()) open = p;
    if (open.is_null()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(open.is_object()) << "the job never asked: " << get(base, bearer()).body;
  EXPECT_EQ(body_of(get(base, bearer()))["state"], "awaiting_operator");
  const std::string url = base + "/prompts/" + open["id"].get<std::string>();
  auto post = [&](const std::string& body) {
    return call(request("POST", url, {{"Authorization", "Bearer " + *token_}, {"Content-Type", "application/json"}}, body));
  };
  expect_problem(post(R"({"answer": "pass", "note": "x"})"), 400, "/note");
  expect_problem(post(R"({"remark": "no answer"})"), 400, "/answer");
  expect_problem(post(R"({"answer": 1})"), 400, "/answer");
  expect_problem(post(R"({"answer": "pass", "remark": 7})"), 400, "/remark");
  expect_problem(post(R"({"answer": "perhaps"})"), 400, "/answer");
  expect_problem(call(request("POST", base + "/prompts/appearance.none", bearer(), R"({"answer": "pass"})")), 404);
  expect_problem(call(request("GET", url, bearer())), 405);
  r = post(R"({"answer": "fail", "remark": "label faded"})");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r)["answer"], "fail");
  EXPECT_EQ(body_of(r)["remark"], "label faded");
  EXPECT_EQ(body_of(r)["answered_by"], "lims");
  expect_problem(post(R"({"answer": "pass"})"), 409);
  EXPECT_EQ(call(request("POST", base + "/cancel", bearer())).status, 200);
}

// The registers over HTTP: operators keep customers and terminals, admins the
// standards; PATCH changes only what may change.
TEST_F(RoutesTest, RegistersOverHttpWithTheirRoles) {
  auto send = [&](const char* method, const std::string& target, const std::string& body, const std::string& token) {
    return call(request(method, target, {{"Authorization", "Bearer " + token}, {"Content-Type", "application/json"}}, body));
  };
  auto r = send("POST", "/api/v1/customers", R"({"name": "Harbour Survey", "address": "1 Quay Road"})", *token_);
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t customer = body_of(r)["id"];
  EXPECT_EQ(header_or_empty(r, "Location"), "/api/v1/customers/" + std::to_string(customer));
  r = send("POST", "/api/v1/terminals",
           R"({"customer": )" + std::to_string(customer) + R"(, "maker": "Acme", "model": "N9", "serial": "R-1"})", *token_);
  ASSERT_EQ(r.status, 201) << r.body;
  const std::string terminal = "/api/v1/terminals/" + std::to_string(body_of(r)["id"].get<std::int64_t>());
  r = send("PATCH", terminal, R"({"limits": {"velocity.deviation_mps": 0.1}})", *token_);
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r)["limits"]["velocity.deviation_mps"], 0.1);
  expect_problem(send("PATCH", terminal, R"({"model": "N10"})", *token_), 400, "/model");
  const std::string standard = R"({"name": "simulator", "identity": "GSIM no. 2", "certificate": "C-1", "U": "0.01 m",
                                   "due": "2099-01-31", "station": "virtual-1"})";
  expect_problem(send("POST", "/api/v1/standards", standard, *token_), 403);
  r = send("POST", "/api/v1/standards", standard, *other_token_);
  ASSERT_EQ(r.status, 201) << r.body;
  r = get("/api/v1/customers?limit=1", bearer());
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_of(r)["customers"].size(), 1u);
  expect_problem(get("/api/v1/customers?limit=0", bearer()), 400, "limit");
  expect_problem(get("/api/v1/standards/123456", bearer()), 404);
  expect_problem(call(request("DELETE", terminal, bearer())), 405);
}

// Guards Idempotency-Key: a retried POST replays the first response and creates nothing.
TEST_F(RoutesTest, IdempotencyKeyReplays) {
  const auto before = job_count();
  Headers h = bearer();
  h.emplace_back("Idempotency-Key", "order-4711");
  const auto first = post_job(httptest::kSmallJob, h);
  ASSERT_EQ(first.status, 201) << first.body;
  EXPECT_FALSE(first.header("Idempotency-Replayed"));
  // The same JSON with other key order and spacing is the same request.
  const std::string same = json::parse(httptest::kSmallJob).dump(2);
  const auto again = post_job(same, h);
  EXPECT_EQ(again.status, 201);
  EXPECT_EQ(again.body, first.body);
  EXPECT_EQ(header_or_empty(again, "Location"), header_or_empty(first, "Location"));
  EXPECT_EQ(header_or_empty(again, "Idempotency-Replayed"), "true");
  EXPECT_EQ(job_count(), before + 1);

  // The key with another body is a client error, not a silent new job.
  expect_problem(post_job(R"({"station":"virtual-1","items":["scale_factor"]})", h), 422, "Idempotency-Key");
  EXPECT_EQ(job_count(), before + 1);

  // Keys belong to the principal: another client's same key is another request.
  Headers other = bearer(*other_token_);
  other.emplace_back("Idempotency-Key", "order-4711");
  const auto theirs = post_job(httptest::kSmallJob, other);
  ASSERT_EQ(theirs.status, 201);
  EXPECT_NE(body_of(theirs)["id"], body_of(first)["id"]);
  EXPECT_EQ(job_count(), before + 2);

  // A refusal is replayed as well.
  Headers k2 = bearer();
  k2.emplace_back("Idempotency-Key", "order-4712");
  const std::string unknown = R"({"station":"bench-9","items":["scale_factor"]})";
  expect_problem(post_job(unknown, k2), 404, "/station");
  const auto replayed = post_job(unknown, k2);
  expect_problem(replayed, 404, "/station");
  EXPECT_EQ(header_or_empty(replayed, "Idempotency-Replayed"), "true");

  Headers long_key = bearer();
  long_key.emplace_back("Idempotency-Key", std::string(201, 'k'));
  expect_problem(post_job(httptest::kSmallJob, long_key), 400, "Idempotency-Key");
  EXPECT_EQ(job_count(), before + 2);
}

TEST_F(RoutesTest, IdempotencyKeyExpiresAfterWindow) {
  RouterConfig cfg;
  cfg.idempotency_window = std::chrono::hours(0);
  Router router(cfg, *bench_->service, *bench_->auth);
  Headers h = bearer();
  h.emplace_back("Idempotency-Key", "short-lived");
  h.emplace_back("Content-Type", "application/json");
  const auto a = router.handle(request("POST", "/api/v1/jobs", h, httptest::kSmallJob));
  ASSERT_EQ(a.status, 201) << a.body;
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  const auto b = router.handle(request("POST", "/api/v1/jobs", h, httptest::kSmallJob));
  ASSERT_EQ(b.status, 201) << b.body;
  EXPECT_NE(body_of(a)["id"], body_of(b)["id"]) << "past the window the key is forgotten";
}

// Guards the body cap: over the limit is 413 (and the connection is not reused).
TEST_F(RoutesTest, BodyOverCapIs413) {
  RouterConfig cfg;
  cfg.max_body_bytes = 64;
  Router router(cfg, *bench_->service, *bench_->auth);
  const auto before = job_count();
  const std::string big = httptest::kSmallJob;
  ASSERT_GT(big.size(), 64u);
  Headers h = bearer();
  h.emplace_back("Content-Type", "application/json");
  auto r = router.handle(request("POST", "/api/v1/jobs?x=1", h, big));
  auto j = expect_problem(r, 413);
  EXPECT_TRUE(r.close_connection);
  EXPECT_EQ(j["instance"], "/api/v1/jobs");
  EXPECT_NE(j["detail"].get<std::string>().find("64 bytes"), std::string::npos) << j;
  // Without credentials the answer is the same: the body is not looked at.
  expect_problem(router.handle(request("POST", "/api/v1/jobs", {}, big)), 413);
  EXPECT_EQ(job_count(), before);
  // At the limit it is accepted.
  const std::string at_limit = R"({"station":"virtual-1","items":["scale_factor"]})";
  ASSERT_LE(at_limit.size(), 64u);
  EXPECT_EQ(router.handle(request("POST", "/api/v1/jobs", h, at_limit)).status, 201);

  r = router.payload_too_large(request("POST", "/api/v1/jobs?limit=3"));
  expect_problem(r, 413);
  EXPECT_TRUE(r.close_connection);
  EXPECT_EQ(body_of(r)["instance"], "/api/v1/jobs");
}

TEST_F(RoutesTest, WebSocketHandshakeAuthorization) {
  auto d = router_->authorize_websocket(request("GET", "/api/v1/ws", {{"Host", "lab:8080"}}));
  ASSERT_TRUE(std::holds_alternative<HttpResponse>(d));
  expect_problem(std::get<HttpResponse>(d), 401);

  Headers h = bearer();
  d = router_->authorize_websocket(request("GET", "/api/v1/ws", h));
  ASSERT_TRUE(std::holds_alternative<server::Principal>(d));
  EXPECT_EQ(std::get<server::Principal>(d).name, "lims");
  EXPECT_EQ(std::get<server::Principal>(d).kind, server::Principal::Kind::token);

  // A page of another site may not open the socket, even with the browser's cookie.
  const Session s = login();
  d = router_->authorize_websocket(
      request("GET", "/api/v1/ws", {{"Cookie", s.cookie}, {"Host", "lab:8080"}, {"Origin", "https://evil.example"}}));
  ASSERT_TRUE(std::holds_alternative<HttpResponse>(d));
  expect_problem(std::get<HttpResponse>(d), 403, "Origin");
  d = router_->authorize_websocket(
      request("GET", "/api/v1/ws", {{"Cookie", s.cookie}, {"Host", "lab:8080"}, {"Origin", "http://LAB:8080"}}));
  ASSERT_TRUE(std::holds_alternative<server::Principal>(d));
  EXPECT_EQ(std::get<server::Principal>(d).name, "alice");
  EXPECT_EQ(std::get<server::Principal>(d).kind, server::Principal::Kind::user);
}

TEST(RouteHelpers, PercentDecode) {
  EXPECT_EQ(server::percent_decode("/a%20b"), "/a b");
  EXPECT_EQ(server::percent_decode("%2e%2E"), "..");
  EXPECT_EQ(server::percent_decode("%41%4a%4A"), "AJJ");
  EXPECT_EQ(server::percent_decode("a%2"), std::nullopt);
  EXPECT_EQ(server::percent_decode("%"), std::nullopt);
  EXPECT_EQ(server::percent_decode("%zz"), std::nullopt);
  EXPECT_EQ(server::percent_decode("a%00b"), std::nullopt);
  EXPECT_EQ(server::percent_decode("plain+text"), "plain+text");
  EXPECT_EQ(server::percent_decode(""), "");
}

TEST(RouteHelpers, OriginMatchesHost) {
  auto with = [](Headers h) { return request("GET", "/", std::move(h)); };
  EXPECT_TRUE(server::origin_matches_host(with({})));
  EXPECT_TRUE(server::origin_matches_host(with({{"Host", "lab:8080"}})));
  EXPECT_TRUE(server::origin_matches_host(with({{"Host", "lab:8080"}, {"Origin", "http://lab:8080"}})));
  EXPECT_TRUE(server::origin_matches_host(with({{"Host", "Lab:8080"}, {"Origin", "https://lab:8080"}})));
  EXPECT_FALSE(server::origin_matches_host(with({{"Host", "lab:8080"}, {"Origin", "http://lab:8081"}})));
  EXPECT_FALSE(server::origin_matches_host(with({{"Host", "lab:8080"}, {"Origin", "http://lab:8080.evil.example"}})));
  EXPECT_FALSE(server::origin_matches_host(with({{"Host", "lab:8080"}, {"Origin", "null"}})));
  EXPECT_FALSE(server::origin_matches_host(with({{"Origin", "http://lab:8080"}})));
}

// ---- static files -----------------------------------------------------------------------
namespace {

class StaticFilesTest : public RoutesTest {
 protected:
  void SetUp() override {
    root_ = std::make_unique<httptest::TempDir>("webroot");
    const fs::path web = root_->path / "dist";
    fs::create_directories(web / "assets");
    write(web / "index.html", "<!doctype html><title>navcal app</title>");
    write(web / "assets" / "app-1234.js", "console.log('app');");
    write(web / "robots.txt", "User-agent: *");
    write(root_->path / "secret.txt", "TOP-SECRET");
    fs::create_symlink(root_->path / "secret.txt", web / "leak.txt");
    RouterConfig cfg;
    cfg.web_root = web.string();
    router_ = std::make_unique<Router>(cfg, *bench_->service, *bench_->auth);
  }
  static void write(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }
  std::unique_ptr<httptest::TempDir> root_;
};

}  // namespace

TEST_F(StaticFilesTest, ServesFilesWithSpaFallback) {
  auto r = get("/");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_NE(r.body.find("navcal app"), std::string::npos);
  EXPECT_EQ(header_or_empty(r, "Content-Type"), "text/html; charset=utf-8");
  EXPECT_EQ(header_or_empty(r, "Cache-Control"), "no-cache");
  EXPECT_EQ(header_or_empty(r, "X-Frame-Options"), "DENY");

  // Client-side routes get index.html.
  for (const char* path : {"/jobs", "/jobs/42", "/stations/virtual-1/", "/assets"}) {
    r = get(path);
    EXPECT_EQ(r.status, 200) << path;
    EXPECT_NE(r.body.find("navcal app"), std::string::npos) << path;
  }
  r = get("/assets/app-1234.js");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "console.log('app');");
  EXPECT_EQ(header_or_empty(r, "Content-Type"), "text/javascript; charset=utf-8");
  EXPECT_EQ(header_or_empty(r, "Cache-Control"), "public, max-age=31536000, immutable");
  r = get("/robots.txt?v=2");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "User-agent: *");
  EXPECT_EQ(header_or_empty(r, "Content-Type"), "text/plain; charset=utf-8");
  EXPECT_EQ(header_or_empty(r, "X-Content-Type-Options"), "nosniff");

  // A missing file is a 404, not the app.
  expect_problem(get("/assets/missing-9999.js"), 404);
  expect_problem(get("/favicon.ico"), 404);
  r = call(request("POST", "/", {}, "x"));
  expect_problem(r, 405);
  EXPECT_EQ(header_or_empty(r, "Allow"), "GET, HEAD");
}

// Guards the web root as a boundary: no way out by .., encoded .., absolute paths,
// backslashes or a symlink.
TEST_F(StaticFilesTest, NoPathTraversal) {
  const char* attacks[] = {
      "/../secret.txt",          "/assets/../../secret.txt", "/%2e%2e/secret.txt", "/%2E%2E/secret.txt",
      "/assets/%2e%2e/%2e%2e/secret.txt", "/..%2fsecret.txt",  "/%2e%2e%2fsecret.txt", "/..%5csecret.txt",
      "/assets%5c..%5c..%5csecret.txt", "/leak.txt", "//etc/passwd", "/%2fetc/passwd", "/%2e%2e",
      "/%00", "/index.html%00.js", "/%zz",
  };
  for (const char* a : attacks) {
    const auto r = get(a);
    EXPECT_TRUE(r.status == 400 || r.status == 404) << a << " → " << r.status;
    EXPECT_EQ(r.body.find("TOP-SECRET"), std::string::npos) << a;
    EXPECT_EQ(r.body.find("root:"), std::string::npos) << a;
    EXPECT_EQ(header_or_empty(r, "Content-Type"), "application/problem+json") << a;
  }
}

TEST_F(StaticFilesTest, NoWebRootShowsHowToBuild) {
  RouterConfig cfg;
  cfg.web_root = (root_->path / "not-built").string();
  Router router(cfg, *bench_->service, *bench_->auth);
  auto r = router.handle(request("GET", "/jobs/3"));
  EXPECT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("npm --prefix web"), std::string::npos);
  EXPECT_NE(r.body.find("not-built"), std::string::npos);
  expect_problem(router.handle(request("GET", "/assets/app.js")), 404);
}
