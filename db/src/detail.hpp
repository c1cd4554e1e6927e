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
