// The WebSocket protocol of /api/v1/ws without sockets: event topics, the hello
// message, client subscribe messages and the slow-client outbox policy.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "navcal/server/version.hpp"
#include "navcal/server/ws_protocol.hpp"

using namespace navcal::server;
using nlohmann::json;

TEST(WsTopics, TopicOfEvent) {
  EXPECT_EQ(ws::topic_of_event(R"({"type":"job.updated","job":{"id":1}})"), ws::kJobs);
  EXPECT_EQ(ws::topic_of_event(R"({"station":{"id":"v"},"type":"station.updated"})"), ws::kStations);
  EXPECT_EQ(ws::topic_of_event(R"({"type":"sample","gyro_dps":[0,0,0]})"), ws::kSamples);
  EXPECT_EQ(ws::topic_of_event(R"({"type":"prompt","job_id":3,"prompt":{"id":"appearance.case"}})"), ws::kJobs);
  EXPECT_EQ(ws::topic_of_event(R"({"type":"hello"})"), 0u);
  EXPECT_EQ(ws::topic_of_event(R"({"type":"job.created"})"), 0u);
  EXPECT_EQ(ws::topic_of_event(R"({"type":"JOB.UPDATED"})"), 0u);
  EXPECT_EQ(ws::topic_of_event(R"({"type":7})"), 0u);
  EXPECT_EQ(ws::topic_of_event(R"({"kind":"job.updated"})"), 0u);
  EXPECT_EQ(ws::topic_of_event(R"(["job.updated"])"), 0u);
  EXPECT_EQ(ws::topic_of_event(R"("job.updated")"), 0u);
  EXPECT_EQ(ws::topic_of_event(R"({"type":"job.updated")"), 0u);  // truncated
  EXPECT_EQ(ws::topic_of_event(""), 0u);
  EXPECT_EQ(ws::kDefaultTopics, ws::kJobs | ws::kStations) << "samples are opt-in";
}

TEST(WsHello, CarriesVersionAndPrincipal) {
  const json u = json::parse(ws::hello_message(Principal{Principal::Kind::user, "alice", "reviewer", "csrf-secret"}));
  EXPECT_EQ(u["type"], "hello");
  EXPECT_EQ(u["version"], std::string(version()));
  EXPECT_EQ(u["user"], (json{{"kind", "user"}, {"name", "alice"}, {"role", "reviewer"}}));
  EXPECT_EQ(u.dump().find("csrf-secret"), std::string::npos) << "the CSRF token is not echoed";

  const json t = json::parse(ws::hello_message(Principal{Principal::Kind::token, "lims \"east\"", "operator", ""}));
  EXPECT_EQ(t["user"]["kind"], "token");
  EXPECT_EQ(t["user"]["name"], "lims \"east\"");
  EXPECT_EQ(t["user"]["role"], "operator");
}

namespace {
json reply_of(const ws::ClientReply& r) {
  json j = json::parse(r.reply);
  EXPECT_EQ(j["type"], "result");
  EXPECT_TRUE(j.contains("id"));
  EXPECT_TRUE(j["ok"].is_boolean());
  return j;
}
}  // namespace

TEST(WsClientMessages, SubscribeReplacesTopics) {
  auto r = ws::handle_client_message(R"({"type":"subscribe","id":1,"topics":["samples"]})", ws::kDefaultTopics);
  EXPECT_EQ(r.topics, ws::kSamples) << "replaces, does not add";
  json j = reply_of(r);
  EXPECT_EQ(j["id"], 1);
  EXPECT_EQ(j["ok"], true);
  EXPECT_FALSE(j.contains("error"));

  r = ws::handle_client_message(R"({"topics":["jobs","stations","samples","jobs"],"type":"subscribe","id":42})",
                                ws::kSamples);
  EXPECT_EQ(r.topics, ws::kJobs | ws::kStations | ws::kSamples);
  EXPECT_EQ(reply_of(r)["id"], 42);

  r = ws::handle_client_message(R"({"type":"subscribe","id":3,"topics":[]})", ws::kDefaultTopics);
  EXPECT_EQ(r.topics, 0u) << "an empty list unsubscribes from everything";
  EXPECT_EQ(reply_of(r)["ok"], true);

  r = ws::handle_client_message(R"({"type":"subscribe","topics":["stations"]})", ws::kJobs);
  EXPECT_EQ(r.topics, ws::kStations);
  EXPECT_TRUE(reply_of(r)["id"].is_null()) << "no id in the request: null in the reply";
}

TEST(WsClientMessages, RefusalsKeepTopicsAndExplain) {
  const unsigned before = ws::kJobs | ws::kSamples;
  struct Case {
    const char* text;
    const char* error_part;
    json id;
  };
  const Case cases[] = {
      {R"({"type":"subscribe","id":1,"topics":["jobs"])", "malformed JSON", nullptr},
      {"", "malformed JSON", nullptr},
      {R"(["subscribe"])", "JSON object", nullptr},
      {R"("subscribe")", "JSON object", nullptr},
      {R"({"type":"subscribe","id":"1","topics":["jobs"]})", "\"id\" must be an integer", nullptr},
      {R"({"type":"subscribe","id":1.5,"topics":["jobs"]})", "\"id\" must be an integer", nullptr},
      {R"({"id":5,"topics":["jobs"]})", "missing \"type\"", 5},
      {R"({"type":3,"id":5})", "missing \"type\"", 5},
      {R"({"type":"unsubscribe","id":6,"topics":["jobs"]})", "unknown message type 'unsubscribe'", 6},
      {R"({"type":"subscribe","id":7})", "\"topics\" must be an array", 7},
      {R"({"type":"subscribe","id":8,"topics":"jobs"})", "\"topics\" must be an array", 8},
      {R"({"type":"subscribe","id":9,"topics":["jobs","weather"]})", "unknown topic \"weather\"", 9},
      {R"({"type":"subscribe","id":10,"topics":["jobs",4]})", "unknown topic 4", 10},
      {R"({"type":"subscribe","id":11,"topics":["Jobs"]})", "unknown topic", 11},
      // Regression: a message nested deeper than a subscribe needs is refused before a tree is built.
      {R"({"type":"subscribe","id":12,"topics":[[[[[[[[["jobs"]]]]]]]]]})", "nested more than 8 levels", nullptr},
      {R"({"type":"subscribe","id":13,"n":1e400})", "beyond the range of a double", nullptr},
  };
  for (const auto& c : cases) {
    const auto r = ws::handle_client_message(c.text, before);
    EXPECT_EQ(r.topics, before) << c.text;
    const json j = json::parse(r.reply);
    EXPECT_EQ(j["type"], "result") << c.text;
    EXPECT_EQ(j["ok"], false) << c.text;
    EXPECT_EQ(j["id"], c.id) << c.text;
    ASSERT_TRUE(j["error"].is_string()) << c.text;
    const std::string e = j["error"];
    EXPECT_NE(e.find(c.error_part), std::string::npos) << c.text << " → " << e;
  }
  // The error says what is accepted.
  const json j = json::parse(ws::handle_client_message(R"({"type":"ping"})", before).reply);
  EXPECT_NE(j["error"].get<std::string>().find("subscribe"), std::string::npos);
  const json k = json::parse(ws::handle_client_message(R"({"type":"subscribe","topics":["x"]})", before).reply);
  for (const char* t : {"jobs", "stations", "samples"})
    EXPECT_NE(k["error"].get<std::string>().find(t), std::string::npos) << t;
}

TEST(WsOutbox, FifoWithinCapacity) {
  ws::Outbox box(3);
  EXPECT_TRUE(box.empty());
  EXPECT_FALSE(box.pop().has_value());
  EXPECT_EQ(box.push("a", false), ws::Outbox::Push::Queued);
  EXPECT_EQ(box.push("b", true), ws::Outbox::Push::Queued);
  EXPECT_EQ(box.push("c", false), ws::Outbox::Push::Queued);
  EXPECT_EQ(box.size(), 3u);
  EXPECT_EQ(box.pop(), "a");
  EXPECT_EQ(box.pop(), "b");
  EXPECT_EQ(box.push("d", false), ws::Outbox::Push::Queued);
  EXPECT_EQ(box.pop(), "c");
  EXPECT_EQ(box.pop(), "d");
  EXPECT_TRUE(box.empty());
  EXPECT_EQ(box.dropped_samples(), 0u);
  EXPECT_EQ(ws::Outbox().push("x", false), ws::Outbox::Push::Queued);
}

// Guards the slow-client policy: samples give way, job and station updates never do.
TEST(WsOutbox, FullDropsOldestSampleFirst) {
  ws::Outbox box(4);
  box.push("job1", false);
  box.push("s1", true);
  box.push("job2", false);
  box.push("s2", true);
  // A job update arrives: the oldest sample (s1) makes room.
  EXPECT_EQ(box.push("job3", false), ws::Outbox::Push::DroppedSample);
  EXPECT_EQ(box.size(), 4u);
  EXPECT_EQ(box.dropped_samples(), 1u);
  // A sample arrives: the oldest waiting sample (s2) is dropped, the new one kept.
  EXPECT_EQ(box.push("s3", true), ws::Outbox::Push::DroppedSample);
  EXPECT_EQ(box.dropped_samples(), 2u);
  EXPECT_EQ(box.pop(), "job1");
  EXPECT_EQ(box.pop(), "job2");
  EXPECT_EQ(box.pop(), "job3");
  EXPECT_EQ(box.pop(), "s3");
  EXPECT_TRUE(box.empty());
}

TEST(WsOutbox, FullOfUpdatesDropsNewSampleThenOverflows) {
  ws::Outbox box(2);
  box.push("job1", false);
  box.push("station1", false);
  EXPECT_EQ(box.push("s1", true), ws::Outbox::Push::DroppedSample) << "the new sample is the one dropped";
  EXPECT_EQ(box.size(), 2u);
  EXPECT_EQ(box.dropped_samples(), 1u);
  EXPECT_EQ(box.push("job2", false), ws::Outbox::Push::Overflow);
  EXPECT_EQ(box.size(), 2u) << "nothing is lost silently: the session closes instead";
  EXPECT_EQ(box.dropped_samples(), 1u);
  EXPECT_EQ(box.pop(), "job1");
  EXPECT_EQ(box.pop(), "station1");
  EXPECT_FALSE(box.pop().has_value());
}

TEST(WsOutbox, ZeroCapacityHoldsOne) {
  ws::Outbox box(0);
  EXPECT_EQ(box.push("job1", false), ws::Outbox::Push::Queued);
  EXPECT_EQ(box.push("job2", false), ws::Outbox::Push::Overflow);
  EXPECT_EQ(box.pop(), "job1");
}

TEST(WsOutbox, DefaultCapacity) {
  ws::Outbox box;
  for (std::size_t i = 0; i < ws::Outbox::kDefaultCapacity; ++i)
    ASSERT_EQ(box.push("job" + std::to_string(i), false), ws::Outbox::Push::Queued) << i;
  EXPECT_EQ(box.push("one more", false), ws::Outbox::Push::Overflow);
  EXPECT_EQ(box.pop(), "job0");
}
