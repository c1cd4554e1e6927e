// RegisterRepository: customers, their terminals, the stations' standards.
#include <sqlite3.h>

#include "detail.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db {
namespace {

constexpr const char* kCustomer = "SELECT id, name, address, created_by, created_at_ms, updated_at_ms FROM customers";
constexpr const char* kTerminal =
    "SELECT id, customer_id, maker, model, serial, limits_json, created_by, created_at_ms, updated_at_ms FROM terminals";
constexpr const char* kStandard =
    "SELECT id, name, identity, certificate, uncertainty, due, station, created_by, created_at_ms, updated_at_ms FROM standards";

CustomerRow read_customer(const Statement& st) {
  return {st.col_int(0), st.col_text(1), st.col_text(2), st.col_text(3), st.col_int(4), st.col_int(5)};
}
TerminalRow read_terminal(const Statement& st) {
  return {st.col_int(0), st.col_int(1), st.col_text(2), st.col_text(3), st.col_text(4),
          st.col_text(5), st.col_text(6), st.col_int(7), st.col_int(8)};
}
StandardRow read_standard(const Statement& st) {
  return {st.col_int(0),  st.col_text(1), st.col_text(2), st.col_text(3), st.col_text(4),
          st.col_text(5), st.col_text(6), st.col_text(7), st.col_int(8),  st.col_int(9)};
}

template <class Row, class Read>
std::vector<Row> page(Database& db, const std::string& base, int limit, std::int64_t before_id, Read read) {
  auto st = db.prepare(base + (before_id > 0 ? " WHERE id < ?" : "") + " ORDER BY id DESC LIMIT ?");
  int i = 1;
  if (before_id > 0) st.bind(i++, before_id);
  st.bind(i, limit);
  std::vector<Row> out;
  while (st.step()) out.push_back(read(st));
  return out;
}

template <class Row, class Read>
std::optional<Row> one(Database& db, const std::string& base, std::int64_t id, Read read) {
  auto st = db.prepare(base + " WHERE id = ?");
  st.bind(1, id);
  std::optional<Row> out;
  if (st.step()) out = read(st);
  return out;
}

}  // namespace

std::int64_t RegisterRepository::add_customer(const CustomerRow& c) {
  return detail::with_purpose("registering customer '" + c.name + "'", [&] {
    auto st = db_->prepare("INSERT INTO customers (name, address, created_by, created_at_ms) VALUES (?, ?, ?, ?)");
    st.bind(1, c.name).bind(2, c.address).bind(3, c.created_by).bind(4, detail::now_ms()).run();
    return db_->last_insert_id();
  });
}

std::optional<CustomerRow> RegisterRepository::customer(std::int64_t id) const {
  return detail::with_purpose("reading customer " + std::to_string(id),
                              [&] { return one<CustomerRow>(*db_, kCustomer, id, read_customer); });
}

std::vector<CustomerRow> RegisterRepository::customers(int limit, std::int64_t before_id) const {
  return detail::with_purpose("listing customers", [&] { return page<CustomerRow>(*db_, kCustomer, limit, before_id, read_customer); });
}

void RegisterRepository::update_customer(const CustomerRow& c) {
  detail::with_purpose("updating customer " + std::to_string(c.id), [&] {
    auto st = db_->prepare("UPDATE customers SET name = ?, address = ?, updated_at_ms = ? WHERE id = ?");
    st.bind(1, c.name).bind(2, c.address).bind(3, detail::now_ms()).bind(4, c.id).run();
  });
}

std::int64_t RegisterRepository::add_terminal(const TerminalRow& t) {
  return detail::with_purpose("registering terminal " + t.maker + " " + t.model + " serial " + t.serial, [&] {
    auto st = db_->prepare(
        "INSERT INTO terminals (customer_id, maker, model, serial, limits_json, created_by, created_at_ms)"
        " VALUES (?, ?, ?, ?, ?, ?, ?)");
    st.bind(1, t.customer_id).bind(2, t.maker).bind(3, t.model).bind(4, t.serial).bind(5, t.limits_json);
    st.bind(6, t.created_by).bind(7, detail::now_ms()).run();
    return db_->last_insert_id();
  });
}

std::optional<TerminalRow> RegisterRepository::terminal(std::int64_t id) const {
  return detail::with_purpose("reading terminal " + std::to_string(id),
                              [&] { return one<TerminalRow>(*db_, kTerminal, id, read_terminal); });
}

std::optional<TerminalRow> RegisterRepository::terminal_by_identity(const std::string& maker, const std::string& model,
                                                                   const std::string& serial) const {
  return detail::with_purpose("looking up terminal " + maker + " " + model + " " + serial, [&] {
    auto st = db_->prepare(std::string(kTerminal) + " WHERE maker = ? AND model = ? AND serial = ?");
    st.bind(1, maker).bind(2, model).bind(3, serial);
    std::optional<TerminalRow> out;
    if (st.step()) out = read_terminal(st);
    return out;
  });
}

std::vector<TerminalRow> RegisterRepository::terminals(int limit, std::int64_t before_id) const {
  return detail::with_purpose("listing terminals", [&] { return page<TerminalRow>(*db_, kTerminal, limit, before_id, read_terminal); });
}

void RegisterRepository::update_terminal(const TerminalRow& t) {
  detail::with_purpose("updating terminal " + std::to_string(t.id), [&] {
    auto st = db_->prepare("UPDATE terminals SET limits_json = ?, updated_at_ms = ? WHERE id = ?");
    st.bind(1, t.limits_json).bind(2, detail::now_ms()).bind(3, t.id).run();
  });
}

std::int64_t RegisterRepository::add_standard(const StandardRow& s) {
  return detail::with_purpose("registering standard '" + s.name + "' (" + s.identity + ")", [&] {
    auto st = db_->prepare(
        "INSERT INTO standards (name, identity, certificate, uncertainty, due, station, created_by, created_at_ms)"
        " VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
    st.bind(1, s.name).bind(2, s.identity).bind(3, s.certificate).bind(4, s.uncertainty).bind(5, s.due);
    st.bind(6, s.station).bind(7, s.created_by).bind(8, detail::now_ms()).run();
    return db_->last_insert_id();
  });
}

std::optional<StandardRow> RegisterRepository::standard(std::int64_t id) const {
  return detail::with_purpose("reading standard " + std::to_string(id),
                              [&] { return one<StandardRow>(*db_, kStandard, id, read_standard); });
}

std::vector<StandardRow> RegisterRepository::standards(int limit, std::int64_t before_id) const {
  return detail::with_purpose("listing standards", [&] { return page<StandardRow>(*db_, kStandard, limit, before_id, read_standard); });
}

std::vector<StandardRow> RegisterRepository::standards_of(const std::string& station) const {
  return detail::with_purpose("listing the standards of station '" + station + "'", [&] {
    auto st = db_->prepare(std::string(kStandard) + " WHERE station = ? ORDER BY id");
    st.bind(1, station);
    std::vector<StandardRow> out;
    while (st.step()) out.push_back(read_standard(st));
    return out;
  });
}

void RegisterRepository::update_standard(const StandardRow& s) {
  detail::with_purpose("updating standard " + std::to_string(s.id), [&] {
    auto st = db_->prepare("UPDATE standards SET certificate = ?, uncertainty = ?, due = ?, updated_at_ms = ? WHERE id = ?");
    st.bind(1, s.certificate).bind(2, s.uncertainty).bind(3, s.due).bind(4, detail::now_ms()).bind(5, s.id).run();
  });
}

}  // namespace navcal::db
