#pragma once
// SHA-256 of bytes as 64 lowercase hex digits (libsodium), for the server's own
// sources: the idempotency digests and the road-log uploads.
#include <sodium.h>

#include <array>
#include <string>
#include <string_view>

namespace navcal::server::detail {

inline std::string sha256_hex(std::string_view bytes) {
  std::array<unsigned char, crypto_hash_sha256_BYTES> d{};
  crypto_hash_sha256(d.data(), reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size());
  std::string hex(d.size() * 2 + 1, '\0');
  sodium_bin2hex(hex.data(), hex.size(), d.data(), d.size());
  hex.pop_back();
  return hex;
}

}  // namespace navcal::server::detail
