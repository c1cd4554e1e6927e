// IdempotencyRepository: Idempotency-Key replays per credential.
#include "navcal/db/idempotency.hpp"

#include <limits>

#include "detail.hpp"

namespace navcal::db {

std::optional<IdempotencyRow> IdempotencyRepository::find(const std::string& principal, const std::string& key,
                                                          std::int64_t not_before_ms) const {
  return detail::with_purpose("looking up an Idempotency-Key", [&]() -> std::optional<IdempotencyRow> {
    auto st = db_->prepare(
        "SELECT principal, key, request_hash, status, headers_json, body, created_at_ms FROM idempotency_keys "
        "WHERE principal = ? AND key = ? AND created_at_ms >= ?");
    st.bind(1, principal).bind(2, key).bind(3, not_before_ms);
    if (!st.step()) return std::nullopt;
    return IdempotencyRow{st.col_text(0), st.col_text(1), st.col_text(2), static_cast<int>(st.col_int(3)),
                          st.col_text(4), st.col_text(5), st.col_int(6)};
  });
}

void IdempotencyRepository::put(const IdempotencyRow& row, std::int64_t not_before_ms, std::size_t max_rows) {
  detail::with_purpose("storing an Idempotency-Key", [&] {
    Database::Transaction tx(*db_);
    auto ins = db_->prepare(
        "INSERT OR REPLACE INTO idempotency_keys (principal, key, request_hash, status, headers_json, body, "
        "created_at_ms) VALUES (?, ?, ?, ?, ?, ?, ?)");
    ins.bind(1, row.principal).bind(2, row.key).bind(3, row.request_hash).bind(4, row.status);
    ins.bind(5, row.headers_json).bind(6, row.body).bind(7, row.created_at_ms).run();
    auto expired = db_->prepare("DELETE FROM idempotency_keys WHERE created_at_ms < ?");
    expired.bind(1, not_before_ms).run();
    // Beyond the bound the oldest go first (ties broken by credential and key, so
    // the choice does not depend on the table's storage order).
    const auto keep = static_cast<std::int64_t>(
        std::min<std::size_t>(max_rows, static_cast<std::size_t>(std::numeric_limits<std::int64_t>::max())));
    auto evict = db_->prepare(
        "DELETE FROM idempotency_keys WHERE (principal, key) IN (SELECT principal, key FROM idempotency_keys "
        "ORDER BY created_at_ms DESC, principal DESC, key DESC LIMIT -1 OFFSET ?)");
    evict.bind(1, keep).run();
    tx.commit();
  });
}

std::int64_t IdempotencyRepository::count() const {
  return detail::with_purpose("counting Idempotency-Keys", [&] {
    auto st = db_->prepare("SELECT COUNT(*) FROM idempotency_keys");
    st.step();
    return st.col_int(0);
  });
}

}  // namespace navcal::db
