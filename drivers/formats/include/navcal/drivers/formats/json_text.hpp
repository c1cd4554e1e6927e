#pragma once
// The one way navcal reads JSON text from outside: request bodies, WebSocket
// messages, uploads, device replies and config files. The nesting depth and the
// size are checked on the raw text before any tree is built, so a document
// nested 100,000 deep is refused in O(n) instead of overflowing the stack in a
// recursive copy or dump later; a number beyond a double (1e400) is refused with
// the same error type as bad syntax.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace navcal::drivers::formats {

struct JsonTextLimits {
  /// Deepest nesting of objects and arrays accepted (the top level is depth 1).
  std::size_t max_depth = 64;
  /// Longest text accepted, in bytes.
  std::size_t max_bytes = std::size_t{64} << 20;
};

/// JSON text that was refused: what was wrong, and the byte offset where it was seen.
struct JsonTextError : std::runtime_error {
  JsonTextError(const std::string& what, std::size_t byte_offset)
      : std::runtime_error(what), byte(byte_offset) {}
  std::size_t byte;  ///< 0-based offset into the text
};

/// Parses `text` within `limits`. Throws JsonTextError, and nothing else, for
/// text that is too long, too deep, not JSON, or holds a number beyond a double.
nlohmann::json parse_json_text(std::string_view text, const JsonTextLimits& limits = {});

/// As parse_json_text, but nullopt instead of an error (for line protocols that
/// count and skip what they cannot read).
std::optional<nlohmann::json> try_parse_json_text(std::string_view text, const JsonTextLimits& limits = {}) noexcept;

/// The byte offset at which `text` first nests deeper than `max_depth`, if it
/// does (brackets inside strings do not count). Exposed for the tests.
std::optional<std::size_t> json_too_deep_at(std::string_view text, std::size_t max_depth) noexcept;

}  // namespace navcal::drivers::formats
