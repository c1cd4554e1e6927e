#include "navcal/drivers/formats/time_tags.hpp"

#include <algorithm>
#include <cstdlib>
#include <limits>

#include "text_fields.hpp"

namespace navcal::drivers::formats {
namespace {

constexpr std::int64_t kGpsEpochDaysSince1970 = 3657;  // 1980-01-06
constexpr std::int64_t kNsPerWeek = core::kSecondsPerWeek * core::kNsPerSecond;

bool two_digits(std::string_view s, std::size_t at, int& v) {
  if (at + 2 > s.size()) return false;
  const char a = s[at], b = s[at + 1];
  if (a < '0' || a > '9' || b < '0' || b > '9') return false;
  v = (a - '0') * 10 + (b - '0');
  return true;
}

bool is_leap_year(int y) { return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0; }

}  // namespace

bool is_valid_date(const UtcDate& d) {
  if (d.year < 1980 || d.year > 9999 || d.month < 1 || d.month > 12 || d.day < 1) return false;
  static constexpr int kDays[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  const int max_day = kDays[d.month - 1] + (d.month == 2 && is_leap_year(d.year) ? 1 : 0);
  return d.day <= max_day;
}

std::int64_t days_from_civil(const UtcDate& d) {
  const std::int64_t y = d.year - (d.month <= 2 ? 1 : 0);
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const std::int64_t yoe = y - era * 400;
  const std::int64_t m = d.month;
  const std::int64_t doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d.day - 1;
  const std::int64_t doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + doe - 719468;
}

UtcDate civil_from_days(std::int64_t z) {
  z += 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const std::int64_t doe = z - era * 146097;
  const std::int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const std::int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const std::int64_t mp = (5 * doy + 2) / 153;
  const std::int64_t d = doy - (153 * mp + 2) / 5 + 1;
  const std::int64_t m = mp < 10 ? mp + 3 : mp - 9;
  const std::int64_t y = yoe + era * 400 + (m <= 2 ? 1 : 0);
  return {static_cast<int>(y), static_cast<int>(m), static_cast<int>(d)};
}

UtcDate add_days(const UtcDate& d, int days) { return civil_from_days(days_from_civil(d) + days); }

std::optional<core::GpsTimeNs> gps_time_from_utc(const UtcDate& date, std::int64_t ns_of_day, int leap_seconds) {
  if (!is_valid_date(date) || ns_of_day < 0 || ns_of_day > kNsPerDay) return std::nullopt;
  if (leap_seconds < -1000 || leap_seconds > 1000) return std::nullopt;
  const std::int64_t days = days_from_civil(date) - kGpsEpochDaysSince1970;
  // Dates after 2272-04-13 are beyond the int64 ns time scale (the sum below
  // would overflow), though is_valid_date accepts them up to 9999.
  if (days > std::numeric_limits<std::int64_t>::max() / kNsPerDay - 2) return std::nullopt;
  const std::int64_t t = days * kNsPerDay + ns_of_day + static_cast<std::int64_t>(leap_seconds) * core::kNsPerSecond;
  if (t < 0) return std::nullopt;
  return t;
}

UtcTime utc_from_gps_time(core::GpsTimeNs t, int leap_seconds) {
  const std::int64_t utc = t - static_cast<std::int64_t>(leap_seconds) * core::kNsPerSecond;
  std::int64_t days = utc / kNsPerDay, rem = utc % kNsPerDay;
  if (rem < 0) {
    rem += kNsPerDay;
    --days;
  }
  return {civil_from_days(days + kGpsEpochDaysSince1970), rem};
}

std::optional<core::GpsTimeNs> gps_time_from_week_tow_ns(long week, std::int64_t tow_ns) {
  if (week < 0 || week > kMaxGpsWeek || tow_ns < 0 || tow_ns >= kNsPerWeek) return std::nullopt;
  return static_cast<std::int64_t>(week) * kNsPerWeek + tow_ns;
}

long resolve_week_rollover(long week, long reference_week) {
  if (week < 0 || week >= 1024) return week;
  if (reference_week < 0) reference_week = 0;
  if (reference_week > kMaxGpsWeek) reference_week = kMaxGpsWeek;
  // week + 1024·k nearest to the reference week.
  const long k = (reference_week - week + 512) / 1024;
  return k > 0 ? week + 1024 * k : week;
}

std::optional<long> week_overlapping(core::GpsTimeNs tow_first, core::GpsTimeNs tow_last, core::GpsTimeNs other_first,
                                     core::GpsTimeNs other_last) {
  constexpr core::GpsTimeNs W = core::kSecondsPerWeek * core::kNsPerSecond;
  if (tow_first > tow_last || other_first > other_last) return std::nullopt;
  // Weeks w with tow_first + w·W ≤ other_last and tow_last + w·W ≥ other_first.
  auto floor_div = [](core::GpsTimeNs a, core::GpsTimeNs b) { return a / b - (a % b != 0 && a < 0 ? 1 : 0); };
  const long lo = std::max<long>(0, static_cast<long>(-floor_div(tow_last - other_first, W)));
  const long hi = std::min<long>(kMaxGpsWeek, static_cast<long>(floor_div(other_last - tow_first, W)));
  if (lo > hi) return std::nullopt;
  const long near = static_cast<long>(floor_div(other_first, W));
  std::optional<long> best;
  core::GpsTimeNs best_overlap = -1;
  for (long w = lo; w <= hi; ++w) {
    const core::GpsTimeNs shift = static_cast<core::GpsTimeNs>(w) * W;
    const core::GpsTimeNs overlap = std::min(tow_last + shift, other_last) - std::max(tow_first + shift, other_first);
    if (overlap > best_overlap || (overlap == best_overlap && std::labs(w - near) < std::labs(*best - near))) {
      best = w;
      best_overlap = overlap;
    }
  }
  return best;
}

bool parse_time_of_day(std::string_view f, std::int64_t& ns_of_day) {
  int hh = 0, mm = 0, ss = 0;
  if (f.size() < 6 || !two_digits(f, 0, hh) || !two_digits(f, 2, mm) || !two_digits(f, 4, ss)) return false;
  if (hh > 23 || mm > 59 || ss > 60) return false;
  std::int64_t frac_ns = 0;
  if (f.size() > 6) {
    if (f[6] != '.' || f.size() == 7) return false;
    std::int64_t scale = 100'000'000;
    for (std::size_t i = 7; i < f.size(); ++i) {
      const char c = f[i];
      if (c < '0' || c > '9') return false;
      if (scale > 0) {
        frac_ns += (c - '0') * scale;
        scale /= 10;
      }
    }
  }
  ns_of_day = ((hh * 60LL + mm) * 60LL + ss) * core::kNsPerSecond + frac_ns;
  return true;
}

bool parse_ddmmyy(std::string_view f, UtcDate& date) {
  int dd = 0, mm = 0, yy = 0;
  if (f.size() != 6 || !two_digits(f, 0, dd) || !two_digits(f, 2, mm) || !two_digits(f, 4, yy)) return false;
  const UtcDate d{yy >= 80 ? 1900 + yy : 2000 + yy, mm, dd};
  if (!is_valid_date(d)) return false;
  date = d;
  return true;
}

std::optional<UtcDate> parse_iso_date(std::string_view s) {
  long y = 0, m = 0, d = 0;
  if (s.size() != 10 || s[4] != '-' || s[7] != '-') return std::nullopt;
  if (!detail::parse_long(s.substr(0, 4), y) || !detail::parse_long(s.substr(5, 2), m) || !detail::parse_long(s.substr(8, 2), d))
    return std::nullopt;
  const UtcDate date{static_cast<int>(y), static_cast<int>(m), static_cast<int>(d)};
  if (!is_valid_date(date)) return std::nullopt;
  return date;
}

}  // namespace navcal::drivers::formats
