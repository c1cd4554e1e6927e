#pragma once
// Webhooks as the Standard Webhooks specification has them
// (github.com/standard-webhooks/standard-webhooks, spec/standard-webhooks.md):
// the secret, the signature, the event types and the URLs a webhook may have.
//
// A delivery is an HTTP POST of a JSON body with the headers
//   webhook-id:        the event's id, the same on every attempt (the receiver's idempotency key)
//   webhook-timestamp: the attempt's time, integer Unix seconds (new on every attempt)
//   webhook-signature: "v1," + base64(HMAC-SHA256(key, id + "." + timestamp + "." + body))
// where key is the base64-decoded part of the secret after "whsec_".
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <variant>

namespace navcal::server::webhooks {

inline constexpr std::string_view kSecretPrefix = "whsec_";
/// Random bytes in a new secret; the specification allows 24…64.
inline constexpr std::size_t kSecretBytes = 32;

/// The only event type so far: a job entered another state (or was seen for the first time).
inline constexpr std::string_view kJobStateChanged = "job.state_changed";
/// Every event type a webhook can receive.
std::span<const std::string_view> event_types();

/// "whsec_" + standard base64 (with padding) of kSecretBytes bytes from randombytes_buf.
std::string new_secret();

/// The key of a secret: the bytes its base64 part decodes to. Throws
/// std::invalid_argument unless the secret is "whsec_" + base64 of 24…64 bytes.
std::string secret_key(std::string_view secret);

/// The webhook-signature header value, "v1,<base64 of the HMAC-SHA256>", for the
/// message `id`, sent at `timestamp_s` (Unix seconds) with `body` exactly as sent.
/// Throws std::invalid_argument for a malformed secret (see secret_key).
std::string sign(std::string_view secret, std::string_view id, std::int64_t timestamp_s, std::string_view body);

/// A webhook's target: where to connect and what to ask for.
struct HttpUrl {
  std::string host;    ///< a name, an IPv4 address, or an IPv6 address without brackets
  std::string port;    ///< "80" when the URL has none
  std::string target;  ///< path and query, "/" when the URL has none
  /// The Host header: host, with ":port" when it is not 80 (IPv6 in brackets).
  std::string host_header() const;
};

/// Parses an absolute http:// URL (at most 2000 characters, no user name, no
/// fragment, no spaces or control characters). Otherwise the reason, which says
/// what to change; https:// is refused because this build has no TLS library.
std::variant<HttpUrl, std::string> parse_http_url(std::string_view url);

}  // namespace navcal::server::webhooks
