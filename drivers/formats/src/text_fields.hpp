#pragma once
// Private helpers shared by the text-format parsers: field splitting into a
// fixed array (no allocation), whole-field number parsing with from_chars,
// exact decimal seconds → integer nanoseconds. Every function accepts any
// bytes (fuzzer-safe): no UB on empty, overlong or non-ASCII input.
#include <array>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <system_error>

namespace navcal::drivers::formats::detail {

inline int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

/// Up to N fields split at `sep`; `count` is the number found (capped at N+1
/// so that "too many" is detectable without storing the surplus).
template <std::size_t N>
struct Fields {
  std::array<std::string_view, N> f{};
  std::size_t count = 0;
  bool too_many() const { return count > N; }
  std::string_view operator[](std::size_t i) const { return f[i]; }
};

template <std::size_t N>
inline void split(std::string_view s, char sep, Fields<N>& out) {
  out.count = 0;
  while (true) {
    const std::size_t pos = s.find(sep);
    if (out.count == N) {
      out.count = N + 1;
      return;
    }
    out.f[out.count++] = s.substr(0, pos);
    if (pos == std::string_view::npos) return;
    s.remove_prefix(pos + 1);
  }
}

inline bool is_space(char c) { return c == ' ' || c == '\t'; }

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

// Whole-field numbers only: from_chars must consume every character, so "1.0x",
// "", " 1" and "+1" are all rejected (terminals never emit them).
inline bool parse_double(std::string_view f, double& out) {
  if (f.empty()) return false;
  const auto [p, ec] = std::from_chars(f.data(), f.data() + f.size(), out, std::chars_format::general);
  return ec == std::errc() && p == f.data() + f.size();
}

/// parse_double that also rejects "nan", "inf" and "infinity".
inline bool parse_finite(std::string_view f, double& out) { return parse_double(f, out) && std::isfinite(out); }

inline bool parse_long(std::string_view f, long& out) {
  if (f.empty()) return false;
  const auto [p, ec] = std::from_chars(f.data(), f.data() + f.size(), out, 10);
  return ec == std::errc() && p == f.data() + f.size();
}

inline bool parse_hex(std::string_view f, std::uint32_t& out) {
  if (f.empty() || f.size() > 8) return false;
  std::uint32_t v = 0;
  for (char c : f) {
    const int h = hex_value(c);
    if (h < 0) return false;
    v = v << 4 | static_cast<std::uint32_t>(h);
  }
  out = v;
  return true;
}

/// Non-negative decimal seconds "123.456789" → exact integer nanoseconds
/// (no binary floating point on the way: a TOW of 370484.3 stays exact).
/// Digits beyond the ninth decimal are rounded half up. Falls back to a
/// double parse for other spellings (e.g. "3.7e5"). `max_s` bounds the
/// integer part so the result cannot overflow.
inline bool parse_seconds_ns(std::string_view f, std::int64_t max_s, std::int64_t& ns) {
  if (f.empty()) return false;
  std::size_t i = 0;
  std::int64_t whole = 0;
  const std::size_t n = f.size();
  while (i < n && f[i] >= '0' && f[i] <= '9') {
    whole = whole * 10 + (f[i] - '0');
    if (whole > max_s) return false;
    ++i;
  }
  const std::size_t int_digits = i;
  std::int64_t frac = 0;
  int frac_digits = 0;
  bool round_up = false;
  if (i < n && f[i] == '.') {
    ++i;
    const std::size_t frac_start = i;
    while (i < n && f[i] >= '0' && f[i] <= '9') {
      if (frac_digits < 9) {
        frac = frac * 10 + (f[i] - '0');
        ++frac_digits;
      } else if (frac_digits == 9 && i == frac_start + 9) {
        round_up = f[i] >= '5';
      }
      ++i;
    }
    if (i == frac_start && int_digits == 0) return false;
  }
  if (i == n && int_digits + (frac_digits > 0 ? 1 : 0) > 0) {
    for (int d = frac_digits; d < 9; ++d) frac *= 10;
    ns = whole * 1'000'000'000 + frac + (round_up ? 1 : 0);
    return ns <= max_s * 1'000'000'000;
  }
  double v = 0;
  if (!parse_finite(f, v) || !(v >= 0.0) || v > static_cast<double>(max_s)) return false;
  ns = static_cast<std::int64_t>(std::llround(v * 1e9));
  return ns <= max_s * 1'000'000'000;
}

}  // namespace navcal::drivers::formats::detail
