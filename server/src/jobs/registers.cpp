#include "navcal/server/jobs/registers.hpp"
#include "navcal/server/jobs/pagination.hpp"

#include <cmath>
#include <ctime>
#include <set>

#include "navcal/server/jobs/refusal.hpp"
#include "navcal/server/jobs/job_request.hpp"

namespace navcal::server::jobs {
namespace {

using nlohmann::json;

[[noreturn]] void bad(const std::string& field, const std::string& detail) {
  throw Refusal(RefusalKind::Invalid, "Invalid register entry", detail, field);
}

void only(const json& body, const std::set<std::string>& allowed) {
  if (!body.is_object()) bad("", "the request body must be a JSON object");
  for (auto it = body.begin(); it != body.end(); ++it)
    if (!allowed.count(it.key())) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      bad("/" + it.key(), "unknown field '" + it.key() + "' (allowed here: " + list + ")");
    }
}

std::string text(const json& body, const std::string& key, bool required, std::size_t max, bool allow_empty = false) {
  const auto it = body.find(key);
  if (it == body.end()) {
    if (required) bad("/" + key, "missing: a string of at most " + std::to_string(max) + " characters");
    return {};
  }
  if (!it->is_string()) bad("/" + key, "must be a string");
  const std::string v = it->get<std::string>();
  if (!allow_empty && v.empty()) bad("/" + key, "must not be empty");
  if (v.size() > max) bad("/" + key, "must be at most " + std::to_string(max) + " characters");
  return v;
}

/// A calendar date YYYY-MM-DD (a real day of the Gregorian calendar).
std::string date(const json& body, const std::string& key, bool required) {
  const std::string v = text(body, key, required, 10);
  if (v.empty()) return v;
  int y = 0, m = 0, d = 0;
  char tail = 0;
  if (v.size() != 10 || std::sscanf(v.c_str(), "%4d-%2d-%2d%c", &y, &m, &d, &tail) != 3 || v[4] != '-' || v[7] != '-')
    bad("/" + key, "must be a date YYYY-MM-DD, got '" + v + "'");
  static const int days[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  const bool leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
  if (y < 1900 || m < 1 || m > 12 || d < 1 || d > days[m - 1] + (m == 2 && leap ? 1 : 0))
    bad("/" + key, "is not a day of the calendar: '" + v + "'");
  return v;
}

std::int64_t id_in(const json& body, const std::string& key) {
  const auto it = body.find(key);
  if (it == body.end()) bad("/" + key, "missing: the id of a registered entry");
  if (!it->is_number_integer() || it->get<std::int64_t>() < 1) bad("/" + key, "must be a positive integer id");
  return it->get<std::int64_t>();
}

/// {"<item>.<quantity>": limit > 0}: the terminal's specification.
std::string limits(const json& body) {
  const auto it = body.find("limits");
  if (it == body.end()) return "{}";
  if (!it->is_object()) bad("/limits", "must be an object {\"<item>.<quantity>\": limit}, e.g. {\"position.deviation_m\": 0.5}");
  for (auto l = it->begin(); l != it->end(); ++l) {
    const std::string f = "/limits/" + l.key();
    const auto dot = l.key().find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == l.key().size() || l.key().size() > 100)
      bad(f, "must name an item and a quantity, '<item>.<quantity>', e.g. 'bias.bias_dph'");
    if (!item_from(l.key().substr(0, dot))) bad(f, "'" + l.key().substr(0, dot) + "' is no calibration item");
    if (!l->is_number() || !std::isfinite(l->get<double>()) || l->get<double>() <= 0)
      bad(f, "must be a positive number in the quantity's unit");
  }
  return it->dump();
}

json iso_ms(std::int64_t ms) {
  if (ms <= 0) return nullptr;
  const std::time_t t = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[40];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return std::string(buf);
}

json customer_json(const db::CustomerRow& c) {
  return {{"id", c.id}, {"name", c.name}, {"address", c.address}, {"created_by", c.created_by},
          {"created_at", iso_ms(c.created_at_ms)}, {"updated_at", iso_ms(c.updated_at_ms)}};
}
json terminal_json(const db::TerminalRow& t) {
  return {{"id", t.id}, {"customer", t.customer_id}, {"maker", t.maker}, {"model", t.model}, {"serial", t.serial},
          {"limits", json::parse(t.limits_json, nullptr, false)}, {"created_by", t.created_by},
          {"created_at", iso_ms(t.created_at_ms)}, {"updated_at", iso_ms(t.updated_at_ms)}};
}
json standard_json(const db::StandardRow& s) {
  return {{"id", s.id}, {"name", s.name}, {"identity", s.identity}, {"certificate", s.certificate}, {"U", s.uncertainty},
          {"due", s.due}, {"station", s.station}, {"created_by", s.created_by},
          {"created_at", iso_ms(s.created_at_ms)}, {"updated_at", iso_ms(s.updated_at_ms)}};
}

[[noreturn]] void unknown(const std::string& reg, std::int64_t id) {
  throw Refusal(RefusalKind::NotFound, "Unknown register entry", "no entry " + std::to_string(id) + " in " + reg);
}

}  // namespace

bool is_register(const std::string& name) { return name == "customers" || name == "terminals" || name == "standards"; }

std::string utc_date_today() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[16];
  std::strftime(buf, sizeof buf, "%Y-%m-%d", &tm);
  return buf;
}

Registers::Registers(std::shared_ptr<db::Database> db, Audit audit, StationExists station_exists)
    : db_(db), repo_(db), audit_(std::move(audit)), station_exists_(std::move(station_exists)) {}

json Registers::create(const std::string& reg, const json& body, const std::string& user) {
  if (reg == "customers") {
    only(body, {"name", "address"});
    db::CustomerRow c;
    c.name = text(body, "name", true, 200);
    c.address = text(body, "address", true, 1000);
    c.created_by = user;
    c.id = repo_.add_customer(c);
    audit_(user, "customer.create", "customer " + std::to_string(c.id) + ": " + c.name);
    return get(reg, c.id);
  }
  if (reg == "terminals") {
    only(body, {"customer", "maker", "model", "serial", "limits"});
    db::TerminalRow t;
    t.customer_id = id_in(body, "customer");
    if (!repo_.customer(t.customer_id)) bad("/customer", "no customer " + std::to_string(t.customer_id) + " (POST /api/v1/customers first)");
    t.maker = text(body, "maker", true, 200);
    t.model = text(body, "model", true, 200);
    t.serial = text(body, "serial", true, 200);
    t.limits_json = limits(body);
    t.created_by = user;
    if (const auto other = repo_.terminal_by_identity(t.maker, t.model, t.serial))
      throw Refusal(RefusalKind::Conflict, "Terminal already registered",
                     t.maker + " " + t.model + " serial " + t.serial + " is terminal " + std::to_string(other->id));
    t.id = repo_.add_terminal(t);
    audit_(user, "terminal.create", "terminal " + std::to_string(t.id) + ": " + t.maker + " " + t.model + " " + t.serial);
    return get(reg, t.id);
  }
  only(body, {"name", "identity", "certificate", "U", "due", "station"});
  db::StandardRow s;
  s.name = text(body, "name", true, 200);
  s.identity = text(body, "identity", true, 200);
  s.certificate = text(body, "certificate", true, 200);
  s.uncertainty = text(body, "U", true, 200);
  s.due = date(body, "due", true);
  s.station = text(body, "station", true, 100);
  if (!station_exists_(s.station)) bad("/station", "no station '" + s.station + "' (see GET /api/v1/stations)");
  s.created_by = user;
  s.id = repo_.add_standard(s);
  audit_(user, "standard.create", "standard " + std::to_string(s.id) + " of " + s.station + ": " + s.name + " " + s.identity +
                                      ", due " + s.due);
  return get(reg, s.id);
}

json Registers::get(const std::string& reg, std::int64_t id) const {
  if (reg == "customers") {
    if (auto c = repo_.customer(id)) return customer_json(*c);
  } else if (reg == "terminals") {
    if (auto t = repo_.terminal(id)) return terminal_json(*t);
  } else if (auto s = repo_.standard(id)) {
    return standard_json(*s);
  }
  unknown(reg, id);
}

json Registers::list(const std::string& reg, int limit, const std::string& cursor) const {
  const std::int64_t before = page_start(limit, cursor);
  json items = json::array();
  std::vector<std::int64_t> ids;
  if (reg == "customers")
    for (const auto& c : repo_.customers(limit + 1, before)) items.push_back(customer_json(c)), ids.push_back(c.id);
  else if (reg == "terminals")
    for (const auto& t : repo_.terminals(limit + 1, before)) items.push_back(terminal_json(t)), ids.push_back(t.id);
  else
    for (const auto& s : repo_.standards(limit + 1, before)) items.push_back(standard_json(s)), ids.push_back(s.id);
  json next = nullptr;
  if (items.size() > static_cast<std::size_t>(limit)) {
    items.erase(items.size() - 1);
    next = std::to_string(ids[static_cast<std::size_t>(limit) - 1]);
  }
  return {{reg, items}, {"next_cursor", next}};
}

json Registers::update(const std::string& reg, std::int64_t id, const json& body, const std::string& user) {
  if (reg == "customers") {
    auto c = repo_.customer(id);
    if (!c) unknown(reg, id);
    only(body, {"name", "address"});
    if (body.contains("name")) c->name = text(body, "name", true, 200);
    if (body.contains("address")) c->address = text(body, "address", true, 1000);
    repo_.update_customer(*c);
    audit_(user, "customer.update", "customer " + std::to_string(id) + ": " + body.dump());
  } else if (reg == "terminals") {
    auto t = repo_.terminal(id);
    if (!t) unknown(reg, id);
    only(body, {"limits"});
    t->limits_json = limits(body);
    repo_.update_terminal(*t);
    audit_(user, "terminal.update", "terminal " + std::to_string(id) + ": " + body.dump());
  } else {
    auto s = repo_.standard(id);
    if (!s) unknown(reg, id);
    only(body, {"certificate", "U", "due"});
    if (body.contains("certificate")) s->certificate = text(body, "certificate", true, 200);
    if (body.contains("U")) s->uncertainty = text(body, "U", true, 200);
    if (body.contains("due")) s->due = date(body, "due", true);
    repo_.update_standard(*s);
    audit_(user, "standard.update", "standard " + std::to_string(id) + ": " + body.dump());
  }
  return get(reg, id);
}

std::vector<db::StandardRow> Registers::overdue(const std::string& station, const std::string& today) const {
  std::vector<db::StandardRow> out;
  for (auto& s : repo_.standards_of(station))
    if (s.due < today) out.push_back(std::move(s));
  return out;
}

json Registers::standards_of(const std::string& station, const std::string& today) const {
  json out = json::array();
  for (const auto& s : repo_.standards_of(station)) {
    json j = standard_json(s);
    j["overdue"] = s.due < today;
    out.push_back(j);
  }
  return out;
}

std::optional<db::CustomerRow> Registers::customer(std::int64_t id) const { return repo_.customer(id); }
std::optional<db::TerminalRow> Registers::terminal(std::int64_t id) const { return repo_.terminal(id); }

}  // namespace navcal::server::jobs
