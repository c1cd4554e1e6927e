#pragma once
// JSON mapping helpers shared by the routes, the jobs service and the CLI.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

namespace navcal::api {

/// Unix time in ms → ISO-8601 UTC with milliseconds, "2024-05-01T12:34:56.789Z".
/// Valid for years 0000…9999; throws std::out_of_range outside.
std::string iso8601_utc_from_unix_ms(std::int64_t unix_ms);

/// ISO-8601 UTC ("…Z" or "+00:00", optional fraction of up to 9 digits) → Unix ms
/// (fraction truncated to ms); nullopt for anything else.
std::optional<std::int64_t> unix_ms_from_iso8601(std::string_view text);

/// A nullable timestamp as the API writes it: null for 0 (the "not yet" of the
/// repositories), else the ISO-8601 string.
nlohmann::json iso8601_or_null(std::int64_t unix_ms);

/// Compact JSON text that never throws on invalid UTF-8 in strings (such bytes
/// become U+FFFD): request data echoed into a response must not turn a 400 into a 500.
std::string to_text(const nlohmann::json& j);

}  // namespace navcal::api
