// The registers beside the jobs: customers, terminals with their specification
// limits (conformity statements on the results), and each station's standards
// (a station holds its queue while one is past due, and says which).
#include <gtest/gtest.h>

#include "job_bench.hpp"

#include <chrono>
#include <optional>
#include <string>
#include <thread>
#include <tuple>

#include "navcal/server/jobs/refusal.hpp"
#include "navcal/server/jobs/registers.hpp"

using namespace navcal;
using nlohmann::json;

namespace {

/// The kind of the engine's refusal and the field it names; nullopt when it accepted.
std::tuple<std::optional<server::jobs::RefusalKind>, std::string> refusal(const std::function<void()>& f) {
  try {
    f();
  } catch (const server::jobs::Refusal& e) {
    return {e.kind(), e.field()};
  }
  return {std::nullopt, ""};
}

}  // namespace

TEST(Registers, CreateListGetAndUpdateWithEveryRefusalNamed) {
  jobtest::JobBench b(50.0, {});
  auto& reg = b.service->registers();
  const json c1 = reg.create("customers", json::parse(R"({"name": "Harbour Survey Ltd", "address": "1 Quay Road"})"), "olga");
  const json c2 = reg.create("customers", json::parse(R"({"name": "北斗导航公司", "address": "北京"})"), "olga");
  EXPECT_EQ(c1["name"], "Harbour Survey Ltd");
  EXPECT_EQ(c2["created_by"], "olga");
  EXPECT_EQ(refusal([&] { reg.create("customers", json::parse(R"({"address": "x"})"), "olga"); }), std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/name")));
  EXPECT_EQ(refusal([&] { reg.create("customers", json::parse(R"({"name": "a", "address": "b", "vat": 1})"), "olga"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/vat")));
  // Newest first, a page of one with a cursor to the next.
  const json page = reg.list("customers", 1, "");
  ASSERT_EQ(page["customers"].size(), 1u);
  EXPECT_EQ(page["customers"][0]["id"], c2["id"]);
  const json next = reg.list("customers", 1, page["next_cursor"].get<std::string>());
  EXPECT_EQ(next["customers"][0]["id"], c1["id"]);
  EXPECT_TRUE(next["next_cursor"].is_null());
  EXPECT_EQ(reg.update("customers", c1["id"], json::parse(R"({"address": "2 Quay Road"})"), "olga")["address"], "2 Quay Road");

  const std::string terminal = R"({"customer": )" + c1["id"].dump() +
                               R"(, "maker": "Acme", "model": "NAV-9", "serial": "A123", "limits": {"position.deviation_m": 0.5}})";
  const json t = reg.create("terminals", json::parse(terminal), "olga");
  EXPECT_EQ(t["limits"]["position.deviation_m"], 0.5);
  EXPECT_EQ(std::get<0>(refusal([&] { reg.create("terminals", json::parse(terminal), "olga"); })), server::jobs::RefusalKind::Conflict) << "registered once";
  EXPECT_EQ(refusal([&] { reg.create("terminals", json::parse(R"({"customer": 999, "maker": "a", "model": "b", "serial": "c"})"), "olga"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/customer")));
  EXPECT_EQ(refusal([&] { reg.update("terminals", t["id"], json::parse(R"({"limits": {"warp.speed": 1}})"), "olga"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/limits/warp.speed")));
  EXPECT_EQ(refusal([&] { reg.update("terminals", t["id"], json::parse(R"({"limits": {"bias.bias_dph": -1}})"), "olga"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/limits/bias.bias_dph")));
  EXPECT_EQ(refusal([&] { reg.update("terminals", t["id"], json::parse(R"({"serial": "B"})"), "olga"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/serial"))) << "the identity of a terminal does not change";

  const auto standard = [&](const std::string& due, const std::string& station) {
    return json{{"name", "rate table"}, {"identity", "TT-3 no. 7"}, {"certificate", "NIM-2026-001"},
                {"U", "5e-5 (k = 2)"}, {"due", due}, {"station", station}};
  };
  EXPECT_EQ(refusal([&] { reg.create("standards", standard("2026-02-30", "virtual-1"), "ada"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/due")));
  EXPECT_EQ(refusal([&] { reg.create("standards", standard("2027/01/01", "virtual-1"), "ada"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/due")));
  EXPECT_EQ(refusal([&] { reg.create("standards", standard("2099-12-31", "virtual-9"), "ada"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/station")));
  const json s = reg.create("standards", standard("2099-12-31", "virtual-1"), "ada");
  EXPECT_EQ(s["due"], "2099-12-31");
  EXPECT_EQ(std::get<0>(refusal([&] { reg.get("standards", 999); })), server::jobs::RefusalKind::NotFound);
  const json st = b.service->station("virtual-1");
  ASSERT_EQ(st["standards"].size(), 1u);
  EXPECT_FALSE(st["standards"][0]["overdue"].get<bool>());
}

TEST(Registers, AJobNamesItsTerminalAndItsResultsStateConformity) {
  jobtest::JobBench b(100.0, {});
  auto& reg = b.service->registers();
  const json c = reg.create("customers", json::parse(R"({"name": "c", "address": "a"})"), "olga");
  const json other = reg.create("customers", json::parse(R"({"name": "d", "address": "a"})"), "olga");
  const json t = reg.create("terminals", json{{"customer", c["id"]}, {"maker", "m"}, {"model", "x"}, {"serial", "1"},
                                              {"limits", {{"bias.bias_dph", 1000.0}}}}, "olga");
  const std::string items = R"(, "items": ["bias"], "params": {"bias": {"dwell_s": 20, "settle_s": 1}})";
  EXPECT_EQ(refusal([&] {
              b.service->create(json::parse(R"({"station": "virtual-1", "customer": )" + other["id"].dump() +
                                            R"(, "terminal": )" + t["id"].dump() + items + "}"), "olga");
            }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/terminal")))
      << "the terminal belongs to another customer";
  EXPECT_EQ(refusal([&] { b.service->create(json::parse(R"({"station": "virtual-1", "terminal": 77)" + items + "}"), "olga"); }),
            std::make_tuple(server::jobs::RefusalKind::Invalid, std::string("/terminal")));
  const json job = b.service->create(json::parse(R"({"station": "virtual-1", "terminal": )" + t["id"].dump() + items + "}"), "olga");
  EXPECT_EQ(job["terminal"], t["id"]);
  EXPECT_EQ(job["customer"], c["id"]) << "the terminal's customer";
  ASSERT_EQ(b.wait_finished(job["id"], std::chrono::seconds(120))["state"], "done");
  for (const json rows = b.service->results(job["id"])["results"]; const auto& r : rows) {
    EXPECT_EQ(r["limit"], 1000.0);
    EXPECT_EQ(r["conforms"], true) << r.dump();
    EXPECT_NE(r["decision_rule"].get<std::string>().find("ILAC-G8"), std::string::npos);
    EXPECT_EQ(r.count("limit"), 1u);
  }
  // A limit inside the uncertainty: no decision is stated; a limit below it: does not conform.
  reg.update("terminals", t["id"], json::parse(R"({"limits": {"bias.bias_dph": 1e-9}})"), "olga");
  for (const json rows = b.service->results(job["id"])["results"]; const auto& r : rows) {
    const double v = std::abs(r["value"].get<double>()), U = r["U"].get<double>();
    if (v - U > 1e-9) EXPECT_EQ(r["conforms"], false) << r.dump();
    else EXPECT_TRUE(r["conforms"].is_null()) << r.dump();
  }
}

TEST(Registers, AStandardPastDueHoldsTheStationsQueueAndSaysWhich) {
  jobtest::JobBench b(100.0, {});
  auto& reg = b.service->registers();
  const json s = reg.create("standards", json{{"name", "rate table"}, {"identity", "TT-3 no. 7"}, {"certificate", "NIM-2020-1"},
                                              {"U", "5e-5 (k = 2)"}, {"due", "2020-01-01"}, {"station", "virtual-1"}},
                            "ada");
  const json job = b.service->create(json::parse(R"({"station": "virtual-1", "items": ["bias"], "params": {"bias": {"dwell_s": 10, "settle_s": 1}}})"), "olga");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const json held = b.service->get(job["id"]);
  EXPECT_EQ(held["state"], "queued");
  const std::string why = held["message"];
  EXPECT_NE(why.find("past due"), std::string::npos) << why;
  EXPECT_NE(why.find("TT-3 no. 7"), std::string::npos) << why;
  EXPECT_NE(why.find("2020-01-01"), std::string::npos) << why;
  const json st = b.service->station("virtual-1");
  EXPECT_EQ(st["state"], "blocked");
  ASSERT_EQ(st["blocked_by"].size(), 1u);
  // Recalibrated: the new certificate and due date let the queue run.
  reg.update("standards", s["id"], json::parse(R"({"certificate": "NIM-2026-9", "due": "2099-12-31"})"), "ada");
  EXPECT_EQ(b.wait_finished(job["id"], std::chrono::seconds(120))["state"], "done");
}
