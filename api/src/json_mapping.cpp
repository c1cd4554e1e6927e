#include "navcal/api/json_mapping.hpp"

#include <chrono>
#include <cstdio>
#include <stdexcept>

namespace navcal::api {

namespace {
using std::chrono::days;
using std::chrono::sys_days;

// Civil calendar arithmetic through <chrono> (proleptic Gregorian, UTC, no leap seconds,
// as Unix time itself).
constexpr std::int64_t kMsPerDay = 86'400'000;

std::int64_t floor_div(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

bool digits(std::string_view s, std::size_t pos, std::size_t n, int& out) {
  if (pos + n > s.size()) return false;
  int v = 0;
  for (std::size_t i = 0; i < n; ++i) {
    char c = s[pos + i];
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  out = v;
  return true;
}
}  // namespace

std::string iso8601_utc_from_unix_ms(std::int64_t unix_ms) {
  const std::int64_t day = floor_div(unix_ms, kMsPerDay);
  const std::int64_t ms_of_day = unix_ms - day * kMsPerDay;
  const std::chrono::year_month_day ymd{sys_days{days{day}}};
  const int year = static_cast<int>(ymd.year());
  if (year < 0 || year > 9999)
    throw std::out_of_range("timestamp " + std::to_string(unix_ms) + " ms is outside the years 0000-9999");
  const auto h = ms_of_day / 3'600'000, m = (ms_of_day / 60'000) % 60, s = (ms_of_day / 1000) % 60,
             ms = ms_of_day % 1000;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02u-%02uT%02lld:%02lld:%02lld.%03lldZ", year,
                static_cast<unsigned>(ymd.month()), static_cast<unsigned>(ymd.day()),
                static_cast<long long>(h), static_cast<long long>(m), static_cast<long long>(s),
                static_cast<long long>(ms));
  return buf;
}

std::optional<std::int64_t> unix_ms_from_iso8601(std::string_view t) {
  int Y, M, D, h, m, s;
  if (t.size() < 20 || !digits(t, 0, 4, Y) || t[4] != '-' || !digits(t, 5, 2, M) || t[7] != '-' ||
      !digits(t, 8, 2, D) || (t[10] != 'T' && t[10] != 't') || !digits(t, 11, 2, h) || t[13] != ':' ||
      !digits(t, 14, 2, m) || t[16] != ':' || !digits(t, 17, 2, s))
    return std::nullopt;
  if (h > 23 || m > 59 || s > 59) return std::nullopt;
  std::size_t pos = 19;
  std::int64_t ms = 0;
  if (pos < t.size() && t[pos] == '.') {
    ++pos;
    std::size_t n = 0;
    while (pos < t.size() && t[pos] >= '0' && t[pos] <= '9') {
      if (n < 3) ms = ms * 10 + (t[pos] - '0');
      ++n;
      ++pos;
    }
    if (n == 0 || n > 9) return std::nullopt;
    for (std::size_t i = n; i < 3; ++i) ms *= 10;
  }
  const std::string_view zone = t.substr(pos);
  if (zone != "Z" && zone != "z" && zone != "+00:00") return std::nullopt;
  const std::chrono::year_month_day ymd{std::chrono::year{Y}, std::chrono::month{static_cast<unsigned>(M)},
                                        std::chrono::day{static_cast<unsigned>(D)}};
  if (!ymd.ok()) return std::nullopt;
  const std::int64_t day = sys_days{ymd}.time_since_epoch().count();
  return day * kMsPerDay + ((h * 60 + m) * 60 + s) * std::int64_t{1000} + ms;
}

nlohmann::json iso8601_or_null(std::int64_t unix_ms) {
  if (unix_ms == 0) return nullptr;
  return iso8601_utc_from_unix_ms(unix_ms);
}

std::string to_text(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace navcal::api
