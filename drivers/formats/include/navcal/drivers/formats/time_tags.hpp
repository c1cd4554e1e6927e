#pragma once
// Time tags of the record formats → int64 ns since the GPS epoch (GPST,
// 1980-01-06 00:00:00). Formats carry either GPS week + seconds of week
// ($GPFPD, $GTIMU, NovAtel, navcal CSV) or UTC (NMEA 0183: time of day in every
// sentence, the date only in RMC and ZDA). UTC becomes GPST by adding the
// GPST − UTC leap-second offset, a parameter (18 s since 2017-01-01; leap
// seconds are announced by the IERS, so a later record may need another value).
#include <cstdint>
#include <optional>
#include <string_view>

#include "navcal/core/time.hpp"

namespace navcal::drivers::formats {

/// GPST − UTC in seconds, valid from 2017-01-01 until the next leap second.
inline constexpr int kDefaultGpsUtcLeapSeconds = 18;

/// The highest GPS week the parsers accept (year 2171; keeps week·604800·1e9
/// far inside int64).
inline constexpr long kMaxGpsWeek = 9999;

inline constexpr std::int64_t kNsPerDay = 86'400LL * core::kNsPerSecond;

/// A proleptic Gregorian calendar date (UTC).
struct UtcDate {
  int year = 0;   ///< e.g. 2024 (four digits)
  int month = 0;  ///< 1…12
  int day = 0;    ///< 1…31 (checked against the month)
  friend bool operator==(const UtcDate&, const UtcDate&) = default;
};

/// True for an existing calendar date in 1980…9999.
bool is_valid_date(const UtcDate& d);

/// Days from 1970-01-01 to `d` (negative before), Howard Hinnant's algorithm.
std::int64_t days_from_civil(const UtcDate& d);
UtcDate civil_from_days(std::int64_t days_since_1970);
UtcDate add_days(const UtcDate& d, int days);

/// UTC date + ns of day → GPST ns. `ns_of_day` may reach 86 400 s (a leap
/// second 23:59:60 is folded onto 00:00:00 of the next day: GPST has no leap
/// seconds). nullopt for an invalid date, a time before the GPS epoch, or a date
/// after 2272-04-13 (beyond int64 nanoseconds).
std::optional<core::GpsTimeNs> gps_time_from_utc(const UtcDate& date, std::int64_t ns_of_day,
                                                 int leap_seconds = kDefaultGpsUtcLeapSeconds);

/// GPST ns → UTC date and ns of day (inverse of gps_time_from_utc).
struct UtcTime {
  UtcDate date;
  std::int64_t ns_of_day = 0;
};
UtcTime utc_from_gps_time(core::GpsTimeNs t, int leap_seconds = kDefaultGpsUtcLeapSeconds);

/// GPS week + seconds of week in ns → GPST ns; nullopt unless
/// 0 ≤ week ≤ kMaxGpsWeek and 0 ≤ tow_ns < 604800 s (never throws).
std::optional<core::GpsTimeNs> gps_time_from_week_tow_ns(long week, std::int64_t tow_ns);

/// A week number that may be truncated to 10 bits (0…1023, as old receivers
/// and some terminals send it) resolved to the full week nearest
/// `reference_week`. Weeks ≥ 1024 are returned unchanged.
long resolve_week_rollover(long week, long reference_week);

/// The GPS week of a record tagged with seconds of week only (an sbgCenter
/// export, read with week 0, so that its tags are seconds of week), taken from
/// a record on full GPS time that it is compared with: the week W for which
/// [tow_first, tow_last] + W weeks overlaps [other_first, other_last] most (the
/// week nearest the other record's first when several overlap as much).
/// nullopt when no week 0…kMaxGpsWeek makes the spans overlap.
std::optional<long> week_overlapping(core::GpsTimeNs tow_first, core::GpsTimeNs tow_last, core::GpsTimeNs other_first,
                                     core::GpsTimeNs other_last);

/// "hhmmss" or "hhmmss.s…" (NMEA time of day) → ns of day; hh 0–23, mm 0–59,
/// ss 0–60 (60: leap second). False for anything else.
bool parse_time_of_day(std::string_view field, std::int64_t& ns_of_day);

/// "ddmmyy" (NMEA RMC date; yy 80–99 → 19yy, 00–79 → 20yy) → date.
bool parse_ddmmyy(std::string_view field, UtcDate& date);

/// "YYYY-MM-DD" → date (for command-line options).
std::optional<UtcDate> parse_iso_date(std::string_view text);

}  // namespace navcal::drivers::formats
