#include "navcal/drivers/formats/flat_json.hpp"

#include <charconv>
#include <cmath>
#include <system_error>

namespace navcal::drivers::formats {
namespace {

bool is_ws(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }

struct Cursor {
  const char* p;
  const char* end;
  void skip_ws() {
    while (p < end && is_ws(*p)) ++p;
  }
  bool eat(char c) {
    skip_ws();
    if (p < end && *p == c) {
      ++p;
      return true;
    }
    return false;
  }
  /// A string without escapes, of printable ASCII; the cursor is on the quote.
  std::optional<std::string_view> string() {
    if (p >= end || *p != '"') return std::nullopt;
    const char* start = ++p;
    while (p < end && *p != '"') {
      const auto c = static_cast<unsigned char>(*p);
      if (c < 0x20 || c >= 0x7f || c == '\\') return std::nullopt;  // escapes, controls, UTF-8: the full parser's
      ++p;
    }
    if (p >= end) return std::nullopt;
    const std::string_view s(start, static_cast<std::size_t>(p - start));
    ++p;
    return s;
  }
  /// A number token by the JSON grammar: -?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)?
  std::optional<FlatJsonValue> number() {
    const char* start = p;
    bool integral = true;
    if (p < end && *p == '-') ++p;
    if (p >= end || !is_digit(*p)) return std::nullopt;
    if (*p == '0') {
      ++p;
    } else {
      while (p < end && is_digit(*p)) ++p;
    }
    if (p < end && *p == '.') {
      integral = false;
      ++p;
      if (p >= end || !is_digit(*p)) return std::nullopt;
      while (p < end && is_digit(*p)) ++p;
    }
    if (p < end && (*p == 'e' || *p == 'E')) {
      integral = false;
      ++p;
      if (p < end && (*p == '+' || *p == '-')) ++p;
      if (p >= end || !is_digit(*p)) return std::nullopt;
      while (p < end && is_digit(*p)) ++p;
    }
    FlatJsonValue v;
    if (integral) {
      v.type = FlatJsonValue::Type::Integer;
      const auto r = std::from_chars(start, p, v.integer);
      if (r.ec != std::errc() || r.ptr != p) return std::nullopt;  // beyond int64: the full parser's
    } else {
      v.type = FlatJsonValue::Type::Number;
      const auto r = std::from_chars(start, p, v.number);
      if (r.ec != std::errc() || r.ptr != p || !std::isfinite(v.number)) return std::nullopt;
    }
    return v;
  }
  bool literal(std::string_view word) {
    if (static_cast<std::size_t>(end - p) < word.size() || std::string_view(p, word.size()) != word) return false;
    p += word.size();
    return true;
  }
  std::optional<FlatJsonValue> value() {
    skip_ws();
    if (p >= end) return std::nullopt;
    FlatJsonValue v;
    switch (*p) {
      case '"': {
        const auto s = string();
        if (!s) return std::nullopt;
        v.type = FlatJsonValue::Type::String;
        v.string = *s;
        return v;
      }
      case 't':
        if (!literal("true")) return std::nullopt;
        v.type = FlatJsonValue::Type::Bool;
        v.boolean = true;
        return v;
      case 'f':
        if (!literal("false")) return std::nullopt;
        v.type = FlatJsonValue::Type::Bool;
        return v;
      case 'n':
        if (!literal("null")) return std::nullopt;
        return v;
      default:
        return number();  // nested objects and arrays decline here too
    }
  }
};

}  // namespace

const FlatJsonValue* FlatJsonObject::find(std::string_view key) const {
  for (std::size_t i = 0; i < n_; ++i)
    if (keys_[i] == key) return &values_[i];
  return nullptr;
}

std::optional<FlatJsonObject> read_flat_json_object(std::string_view text) noexcept {
  Cursor c{text.data(), text.data() + text.size()};
  FlatJsonObject o;
  if (!c.eat('{')) return std::nullopt;
  if (!c.eat('}')) {
    do {
      c.skip_ws();
      const auto key = c.string();
      if (!key || !c.eat(':')) return std::nullopt;
      auto v = c.value();
      if (!v) return std::nullopt;
      if (o.n_ == FlatJsonObject::kMaxMembers || o.find(*key)) return std::nullopt;  // too many, or a key twice
      o.keys_[o.n_] = *key;
      o.values_[o.n_] = *v;
      ++o.n_;
    } while (c.eat(','));
    if (!c.eat('}')) return std::nullopt;
  }
  c.skip_ws();
  if (c.p != c.end) return std::nullopt;
  return o;
}

}  // namespace navcal::drivers::formats
