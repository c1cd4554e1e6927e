#include "detail.hpp"

#include <limits>

namespace navcal::db::detail {

std::string to_hex(std::span<const std::uint8_t> bytes) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(bytes.size() * 2);
  for (std::uint8_t b : bytes) {
    out.push_back(kDigits[b >> 4]);
    out.push_back(kDigits[b & 0x0F]);
  }
  return out;
}

Sha256::Sha256() { crypto_hash_sha256_init(&st_); }

Sha256& Sha256::bytes(const void* data, std::size_t n) {
  if (n > 0) crypto_hash_sha256_update(&st_, static_cast<const unsigned char*>(data), n);
  return *this;
}

Sha256& Sha256::u32_le(std::uint32_t v) {
  std::uint8_t b[4];
  for (int i = 0; i < 4; ++i) b[i] = static_cast<std::uint8_t>(v >> (8 * i));
  return bytes(b, sizeof b);
}

Sha256& Sha256::u64_le(std::uint64_t v) {
  std::uint8_t b[8];
  for (int i = 0; i < 8; ++i) b[i] = static_cast<std::uint8_t>(v >> (8 * i));
  return bytes(b, sizeof b);
}

Sha256& Sha256::i64_le(std::int64_t v) { return u64_le(static_cast<std::uint64_t>(v)); }

Sha256& Sha256::string(std::string_view s) {
  if (s.size() > std::numeric_limits<std::uint32_t>::max()) {
    throw DbError("cannot hash a field of " + std::to_string(s.size()) + " bytes (limit 4 GiB)");
  }
  u32_le(static_cast<std::uint32_t>(s.size()));
  return bytes(s.data(), s.size());
}

std::array<std::uint8_t, crypto_hash_sha256_BYTES> Sha256::finish() {
  std::array<std::uint8_t, crypto_hash_sha256_BYTES> out{};
  crypto_hash_sha256_final(&st_, out.data());
  return out;
}

}  // namespace navcal::db::detail
