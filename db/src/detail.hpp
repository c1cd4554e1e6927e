#pragma once
// Helpers shared by the repositories (not part of the public interface).
#include <sodium.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "navcal/db/database.hpp"

namespace navcal::db::detail {

/// Unix time in ms from the system clock: the one clock every stored timestamp uses.
inline std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Runs `f`; a DbError it throws is rethrown with `purpose` in front, so the
/// message says what the program was doing, not only what SQLite refused.
template <class F>
auto with_purpose(std::string_view purpose, F&& f) -> decltype(std::forward<F>(f)()) {
  try {
    return std::forward<F>(f)();
  } catch (const DbError& e) {
    throw DbError(std::string(purpose) + ": " + e.what(), e.code());
  }
}

std::string to_hex(std::span<const std::uint8_t> bytes);

/// "SELECT <columns> FROM <table> <rest>".
inline std::string select_from(std::string_view columns, std::string_view table, std::string_view rest) {
  return "SELECT " + std::string(columns) + " FROM " + std::string(table) + " " + std::string(rest);
}

/// One page of a cursor listing: up to `limit` rows of `table`, highest id first,
/// below `before_id` when it is > 0 (the cursor is the last id of the page before).
template <class Read>
auto newest_first(Database& db, std::string_view columns, std::string_view table, int limit, std::int64_t before_id,
                  Read read) {
  auto st = db.prepare(select_from(columns, table, "WHERE (?1 <= 0 OR id < ?1) ORDER BY id DESC LIMIT ?2"));
  st.bind(1, before_id).bind(2, limit);
  std::vector<decltype(read(st))> out;
  while (st.step()) out.push_back(read(st));
  return out;
}

/// Incremental SHA-256 (libsodium crypto_hash_sha256) with little-endian field writers.
class Sha256 {
 public:
  Sha256();
  Sha256& bytes(const void* data, std::size_t n);
  Sha256& u32_le(std::uint32_t v);
  Sha256& i64_le(std::int64_t v);
  Sha256& u64_le(std::uint64_t v);
  /// u32 LE byte length, then the bytes.
  Sha256& string(std::string_view s);
  std::array<std::uint8_t, crypto_hash_sha256_BYTES> finish();

 private:
  crypto_hash_sha256_state st_;
};

}  // namespace navcal::db::detail
