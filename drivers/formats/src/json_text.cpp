#include "navcal/drivers/formats/json_text.hpp"

namespace navcal::drivers::formats {

std::optional<std::size_t> json_too_deep_at(std::string_view text, std::size_t max_depth) noexcept {
  std::size_t depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') ++i;  // the escaped character cannot end the string
      else if (c == '"') in_string = false;
      continue;
    }
    switch (c) {
      case '"': in_string = true; break;
      case '{':
      case '[':
        if (++depth > max_depth) return i;
        break;
      case '}':
      case ']':
        if (depth > 0) --depth;  // unbalanced text is the parser's to report
        break;
      default: break;
    }
  }
  return std::nullopt;
}

nlohmann::json parse_json_text(std::string_view text, const JsonTextLimits& limits) {
  if (text.size() > limits.max_bytes)
    throw JsonTextError("the JSON text is " + std::to_string(text.size()) + " bytes, more than the " +
                            std::to_string(limits.max_bytes) + " accepted",
                        limits.max_bytes);
  if (const auto at = json_too_deep_at(text, limits.max_depth))
    throw JsonTextError("the JSON is nested more than " + std::to_string(limits.max_depth) +
                            " levels deep at byte " + std::to_string(*at),
                        *at);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // what(): "[json.exception.parse_error.101] parse error at line 1, column 18: syntax error …"
    std::string_view msg = e.what();
    if (const auto colon = msg.find(": "); colon != std::string_view::npos) msg.remove_prefix(colon + 2);
    const std::size_t byte = e.byte > 0 ? e.byte - 1 : 0;
    throw JsonTextError("malformed JSON at byte " + std::to_string(byte) + ": " + std::string(msg), byte);
  } catch (const nlohmann::json::exception& e) {
    // out_of_range.406 "number overflow parsing '1e400'", and anything else the
    // library may add: bad input, never a server error.
    std::string_view msg = e.what();
    if (const auto bracket = msg.find("] "); bracket != std::string_view::npos) msg.remove_prefix(bracket + 2);
    if (e.id == 406)
      throw JsonTextError("a number in the JSON is beyond the range of a double (" + std::string(msg) + ")", 0);
    throw JsonTextError("JSON not accepted: " + std::string(msg), 0);
  }
}

std::optional<nlohmann::json> try_parse_json_text(std::string_view text, const JsonTextLimits& limits) noexcept {
  try {
    return parse_json_text(text, limits);
  } catch (...) {
    return std::nullopt;
  }
}

}  // namespace navcal::drivers::formats
