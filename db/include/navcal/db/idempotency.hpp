#pragma once
// Idempotency-Key replays, kept across restarts: per credential and key, the
// hash of the request first sent and the response it got. Times are Unix ms.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "navcal/db/database.hpp"

namespace navcal::db {

struct IdempotencyRow {
  std::string principal;     ///< who sent it: "user:<id>" or "token:<id>"
  std::string key;           ///< the Idempotency-Key header
  std::string request_hash;  ///< what was sent (the caller's canonical hash)
  int status = 0;            ///< the response as first sent: status, headers (JSON text), body
  std::string headers_json;
  std::string body;
  std::int64_t created_at_ms = 0;
};

class IdempotencyRepository {
 public:
  explicit IdempotencyRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}

  /// The row for (principal, key) stored at or after `not_before_ms`; nullopt
  /// when there is none (or only an older one, which no longer counts).
  std::optional<IdempotencyRow> find(const std::string& principal, const std::string& key,
                                     std::int64_t not_before_ms) const;
  /// Stores the row (replacing an older one of the same principal and key), then
  /// forgets every row older than `not_before_ms` and, beyond `max_rows`, the
  /// oldest; one transaction.
  void put(const IdempotencyRow& row, std::int64_t not_before_ms, std::size_t max_rows);
  std::int64_t count() const;

 private:
  std::shared_ptr<Database> db_;
};

}  // namespace navcal::db
