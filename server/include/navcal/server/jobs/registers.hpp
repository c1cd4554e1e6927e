#pragma once
// The registers a lab keeps beside its jobs: customers, their terminals (each
// with the limits of its own specification, for conformity statements), and
// each station's measurement standards with their calibration due dates (a
// station does not start a job while one of its standards is past due).
// Validation names the field (Refusal Invalid with a JSON pointer); lists are
// newest first with cursor pagination, as the jobs list.
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "navcal/db/repositories.hpp"

namespace navcal::server::jobs {

/// The register names of the routes: "customers", "terminals", "standards".
bool is_register(const std::string& name);

/// Today's date in UTC, YYYY-MM-DD.
std::string utc_date_today();

class Registers {
 public:
  using Audit = std::function<void(const std::string& actor, const std::string& action, const std::string& detail)>;
  using StationExists = std::function<bool(const std::string& id)>;
  Registers(std::shared_ptr<db::Database> db, Audit audit, StationExists station_exists);

  /// POST /api/v1/{register}: 201's body. Throws Refusal Invalid naming the field.
  nlohmann::json create(const std::string& reg, const nlohmann::json& body, const std::string& user);
  /// GET /api/v1/{register}/{id}; NotFound Refusal.
  nlohmann::json get(const std::string& reg, std::int64_t id) const;
  /// GET /api/v1/{register}?limit=&cursor= → {"<register>": [...], "next_cursor"}.
  nlohmann::json list(const std::string& reg, int limit, const std::string& cursor) const;
  /// PATCH /api/v1/{register}/{id}: customers name and address; terminals limits;
  /// standards certificate, U and due (after a recalibration).
  nlohmann::json update(const std::string& reg, std::int64_t id, const nlohmann::json& body, const std::string& user);

  /// The station's standards past due on `today` (YYYY-MM-DD): due before today.
  std::vector<db::StandardRow> overdue(const std::string& station, const std::string& today) const;
  /// The station's standards as JSON, each with "overdue" on `today`.
  nlohmann::json standards_of(const std::string& station, const std::string& today) const;
  std::optional<db::CustomerRow> customer(std::int64_t id) const;
  std::optional<db::TerminalRow> terminal(std::int64_t id) const;

 private:
  std::shared_ptr<db::Database> db_;
  db::RegisterRepository repo_;
  Audit audit_;
  StationExists station_exists_;
};

}  // namespace navcal::server::jobs
