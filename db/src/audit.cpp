// AuditLog: append-only, hash-chained. Chain layout in repositories.hpp.
#include <sodium.h>

#include <array>

#include "detail.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db {
namespace {

using Digest = std::array<std::uint8_t, crypto_hash_sha256_BYTES>;

Digest entry_hash(const Digest& prev, std::int64_t time_ms, std::string_view actor, std::string_view action,
                  std::string_view detail_text) {
  detail::Sha256 h;
  h.bytes(prev.data(), prev.size()).i64_le(time_ms).string(actor).string(action).string(detail_text);
  return h.finish();
}

/// False when `hex` is not exactly 64 hex digits.
bool from_hex(const std::string& hex, Digest& out) {
  std::size_t len = 0;
  const char* end = nullptr;
  if (hex.size() != 2 * out.size()) return false;
  if (sodium_hex2bin(out.data(), out.size(), hex.data(), hex.size(), nullptr, &len, &end) != 0) return false;
  return len == out.size() && end == hex.data() + hex.size();
}

}  // namespace

void AuditLog::append(const std::string& actor, const std::string& action, const std::string& detail_text) {
  detail::with_purpose("appending audit entry '" + action + "' by '" + actor + "'", [&] {
    // One write transaction: read the chain's head and extend it, so concurrent
    // writers (threads or processes) cannot fork the chain.
    Database::Transaction tx(*db_);
    Digest prev{};
    {
      auto st = db_->prepare("SELECT seq, hash FROM audit_log ORDER BY seq DESC LIMIT 1");
      if (st.step() && !from_hex(st.col_text(1), prev)) {
        throw DbError("the audit log's last entry (seq " + std::to_string(st.col_int(0)) +
                      ") has a malformed hash; the log was altered outside navcal");
      }
    }
    const std::int64_t time_ms = detail::now_ms();
    const Digest hash = entry_hash(prev, time_ms, actor, action, detail_text);
    auto ins = db_->prepare(
        "INSERT INTO audit_log (time_ms, actor, action, detail, prev_hash, hash) VALUES (?, ?, ?, ?, ?, ?)");
    ins.bind(1, time_ms)
        .bind(2, actor)
        .bind(3, action)
        .bind(4, detail_text)
        .bind(5, detail::to_hex(prev))
        .bind(6, detail::to_hex(hash))
        .run();
    tx.commit();
  });
}

bool AuditLog::verify() const {
  return detail::with_purpose("verifying the audit log", [&] {
    // A transaction gives one consistent snapshot of the log and its sequence counter.
    Database::Transaction tx(*db_);
    Digest prev{};
    std::int64_t expected_seq = 1;
    {
      auto st = db_->prepare("SELECT seq, time_ms, actor, action, detail, prev_hash, hash FROM audit_log ORDER BY seq");
      while (st.step()) {
        if (st.col_int(0) != expected_seq) return false;  // a row removed (or renumbered)
        if (st.col_text(5) != detail::to_hex(prev)) return false;
        const Digest h = entry_hash(prev, st.col_int(1), st.col_text(2), st.col_text(3), st.col_text(4));
        if (st.col_text(6) != detail::to_hex(h)) return false;
        prev = h;
        ++expected_seq;
      }
    }
    // AUTOINCREMENT remembers the highest seq ever issued: rows cut from the end
    // leave it ahead of the last row kept.
    const std::int64_t last_seq = expected_seq - 1;
    auto seqst = db_->prepare("SELECT seq FROM sqlite_sequence WHERE name = 'audit_log'");
    const std::int64_t issued = seqst.step() ? seqst.col_int(0) : 0;
    return issued == last_seq;
  });
}

}  // namespace navcal::db
