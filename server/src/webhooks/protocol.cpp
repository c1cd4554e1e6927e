#include "navcal/server/webhooks/protocol.hpp"

#include <sodium.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <stdexcept>

namespace navcal::server::webhooks {
namespace {

constexpr std::size_t kMinKeyBytes = 24;
constexpr std::size_t kMaxKeyBytes = 64;
constexpr std::size_t kMaxUrlLength = 2000;
constexpr std::size_t kMaxHostLength = 253;
constexpr std::array<std::string_view, 1> kEventTypes = {kJobStateChanged};

std::string base64(const unsigned char* data, std::size_t n) {
  std::string out(sodium_base64_ENCODED_LEN(n, sodium_base64_VARIANT_ORIGINAL), '\0');
  sodium_bin2base64(out.data(), out.size(), data, n, sodium_base64_VARIANT_ORIGINAL);
  out.pop_back();  // the terminating NUL
  return out;
}

bool starts_with_nocase(std::string_view s, std::string_view prefix) {
  return s.size() >= prefix.size() && std::equal(prefix.begin(), prefix.end(), s.begin(), [](char p, char c) {
           return p == ((c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c);
         });
}

bool is_host_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '-';
}

bool is_ipv6_char(char c) {
  return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F') || c == ':' || c == '.';
}

}  // namespace

std::span<const std::string_view> event_types() { return kEventTypes; }

std::string new_secret() {
  if (sodium_init() < 0) throw std::runtime_error("libsodium could not initialise; check the installation of libsodium");
  std::array<unsigned char, kSecretBytes> key{};
  randombytes_buf(key.data(), key.size());
  std::string out = std::string(kSecretPrefix) + base64(key.data(), key.size());
  sodium_memzero(key.data(), key.size());
  return out;
}

std::string secret_key(std::string_view secret) {
  const auto malformed = [] {
    return std::invalid_argument("a webhook secret is \"whsec_\" followed by the base64 of " +
                                 std::to_string(kMinKeyBytes) + "–" + std::to_string(kMaxKeyBytes) + " bytes");
  };
  if (!secret.starts_with(kSecretPrefix)) throw malformed();
  const std::string_view b64 = secret.substr(kSecretPrefix.size());
  std::string key(kMaxKeyBytes, '\0');
  std::size_t len = 0;
  const char* end = nullptr;
  if (sodium_base642bin(reinterpret_cast<unsigned char*>(key.data()), key.size(), b64.data(), b64.size(), nullptr,
                        &len, &end, sodium_base64_VARIANT_ORIGINAL) != 0 ||
      end != b64.data() + b64.size() || len < kMinKeyBytes)
    throw malformed();
  key.resize(len);
  return key;
}

std::string sign(std::string_view secret, std::string_view id, std::int64_t timestamp_s, std::string_view body) {
  std::string key = secret_key(secret);
  const std::string prefix = std::string(id) + "." + std::to_string(timestamp_s) + ".";
  crypto_auth_hmacsha256_state st;
  crypto_auth_hmacsha256_init(&st, reinterpret_cast<const unsigned char*>(key.data()), key.size());
  crypto_auth_hmacsha256_update(&st, reinterpret_cast<const unsigned char*>(prefix.data()), prefix.size());
  crypto_auth_hmacsha256_update(&st, reinterpret_cast<const unsigned char*>(body.data()), body.size());
  std::array<unsigned char, crypto_auth_hmacsha256_BYTES> mac{};
  crypto_auth_hmacsha256_final(&st, mac.data());
  sodium_memzero(key.data(), key.size());
  sodium_memzero(&st, sizeof st);
  return "v1," + base64(mac.data(), mac.size());
}

std::string HttpUrl::host_header() const {
  const std::string h = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  return port == "80" ? h : h + ":" + port;
}

std::variant<HttpUrl, std::string> parse_http_url(std::string_view url) {
  if (starts_with_nocase(url, "https://"))
    return std::string("https:// is not supported: this build of navcal has no TLS library, so webhooks are sent "
                       "over plain http:// only; give an http:// URL on a network you trust (the signature still "
                       "proves each message came from this server), or an http:// proxy that forwards to https");
  if (!starts_with_nocase(url, "http://")) return std::string("the URL must start with http://");
  if (url.size() > kMaxUrlLength) return "the URL must have at most " + std::to_string(kMaxUrlLength) + " characters";
  for (char c : url)
    if (static_cast<unsigned char>(c) <= 0x20 || static_cast<unsigned char>(c) >= 0x7f)
      return std::string("the URL must not hold spaces, control or non-ASCII characters; percent-encode them");
  if (url.find('#') != std::string_view::npos) return std::string("the URL must not have a fragment ('#…')");

  std::string_view rest = url.substr(7);
  const auto authority_end = std::min(rest.find_first_of("/?"), rest.size());
  std::string_view authority = rest.substr(0, authority_end);
  std::string_view target = rest.substr(authority_end);
  if (authority.find('@') != std::string_view::npos)
    return std::string("the URL must not hold a user name or password ('…@'); the signature authenticates navcal");

  HttpUrl out;
  std::string_view port;
  if (authority.starts_with('[')) {
    const auto close = authority.find(']');
    if (close == std::string_view::npos) return std::string("the URL's IPv6 address lacks its closing ']'");
    out.host = std::string(authority.substr(1, close - 1));
    if (out.host.empty() || !std::all_of(out.host.begin(), out.host.end(), is_ipv6_char))
      return std::string("the URL's IPv6 address in brackets is malformed");
    const std::string_view after = authority.substr(close + 1);
    if (!after.empty()) {
      if (!after.starts_with(':')) return std::string("the URL has characters after its IPv6 address");
      port = after.substr(1);
      if (port.empty()) return std::string("the URL's port is empty");
    }
  } else {
    const auto colon = authority.find(':');
    out.host = std::string(authority.substr(0, colon));
    if (colon != std::string_view::npos) {
      port = authority.substr(colon + 1);
      if (port.empty()) return std::string("the URL's port is empty");
    }
    if (out.host.empty()) return std::string("the URL has no host");
    if (out.host.size() > kMaxHostLength || !std::all_of(out.host.begin(), out.host.end(), is_host_char))
      return std::string("the URL's host must be a name or address of letters, digits, '.' and '-'");
  }
  if (!port.empty()) {
    int p = 0;
    const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
    if (ec != std::errc{} || end != port.data() + port.size() || p < 1 || p > 65535)
      return "the URL's port must be a number 1…65535, got '" + std::string(port) + "'";
    out.port = std::to_string(p);
  } else {
    out.port = "80";
  }
  out.target = target.empty() || target.front() == '?' ? "/" + std::string(target) : std::string(target);
  return out;
}

}  // namespace navcal::server::webhooks
