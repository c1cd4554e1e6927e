// Time tags of the record formats: UTC ↔ GPST, week/TOW, NMEA time and date fields.
#include <gtest/gtest.h>

#include "navcal/drivers/formats/time_tags.hpp"

using namespace navcal;
using namespace navcal::drivers::formats;

namespace {
constexpr std::int64_t kS = 1'000'000'000;
constexpr std::int64_t kWeekS = 604'800;
}  // namespace

TEST(FormatsTime, CivilDaysAgreeWithKnownDates) {
  EXPECT_EQ(days_from_civil({1970, 1, 1}), 0);
  EXPECT_EQ(days_from_civil({1980, 1, 6}), 3657);  // the GPS epoch
  EXPECT_EQ(days_from_civil({2000, 3, 1}), 11017);
  for (std::int64_t d : {0LL, 3657LL, 11016LL, 11017LL, 17167LL, 20000LL, 2932896LL}) {
    EXPECT_EQ(days_from_civil(civil_from_days(d)), d);
  }
  EXPECT_EQ(add_days({2024, 2, 28}, 1), (UtcDate{2024, 2, 29}));
  EXPECT_EQ(add_days({2023, 12, 31}, 1), (UtcDate{2024, 1, 1}));
  EXPECT_EQ(add_days({2024, 3, 1}, -1), (UtcDate{2024, 2, 29}));
}

TEST(FormatsTime, DateValidity) {
  EXPECT_TRUE(is_valid_date({2024, 2, 29}));
  EXPECT_FALSE(is_valid_date({2023, 2, 29}));
  EXPECT_FALSE(is_valid_date({1900, 2, 28}));  // before the GPS epoch's year
  EXPECT_TRUE(is_valid_date({2000, 2, 29}));
  EXPECT_FALSE(is_valid_date({2024, 13, 1}));
  EXPECT_FALSE(is_valid_date({2024, 4, 31}));
}

// GPS week 1930 began on Sunday 2017-01-01 00:00:00 GPST, when GPST − UTC
// became 18 s: UTC midnight that day is TOW 18 s of week 1930.
TEST(FormatsTime, UtcToGpstUsesTheLeapSecondOffset) {
  const auto t = gps_time_from_utc({2017, 1, 1}, 0);
  ASSERT_TRUE(t);
  EXPECT_EQ(*t, (1930 * kWeekS + 18) * kS);
  // The offset is a parameter: 17 s was right during 2016.
  EXPECT_EQ(*gps_time_from_utc({2016, 12, 31}, 86'399 * kS, 17), (1930 * kWeekS - 1 + 17) * kS);
  // GPS epoch: UTC = GPST there (offset 0 then).
  EXPECT_EQ(*gps_time_from_utc({1980, 1, 6}, 0, 0), 0);
  EXPECT_FALSE(gps_time_from_utc({1980, 1, 5}, 0, 0));  // before the epoch
  EXPECT_FALSE(gps_time_from_utc({2023, 2, 29}, 0));    // no such day
  // A leap second 23:59:60 folds onto the next midnight.
  EXPECT_EQ(*gps_time_from_utc({2016, 12, 31}, 86'400 * kS, 17), *gps_time_from_utc({2017, 1, 1}, 0, 17));
}

TEST(FormatsTime, UtcFromGpsTimeInvertsIt) {
  const std::int64_t tod = (9 * 3600 + 33 * 60 + 10) * kS + 800'000'000;
  const auto t = gps_time_from_utc({2024, 6, 30}, tod);
  ASSERT_TRUE(t);
  const UtcTime u = utc_from_gps_time(*t);
  EXPECT_EQ(u.date, (UtcDate{2024, 6, 30}));
  EXPECT_EQ(u.ns_of_day, tod);
  // Just after GPST midnight the UTC day is still the previous one.
  const UtcTime v = utc_from_gps_time(*gps_time_from_utc({2024, 7, 1}, 0) - 1);
  EXPECT_EQ(v.date, (UtcDate{2024, 6, 30}));
}

// Regression (fuzz_nmea0183): a valid date far in the future (a ZDA year up to
// 9999) overflowed days · ns per day — undefined behaviour, a wrapped time tag.
// Dates beyond the int64 ns scale (after 2272-04-13) now give nullopt.
TEST(FormatsTime, UtcDatesBeyondTheNsTimeScaleAreRejected) {
  EXPECT_TRUE(is_valid_date({4048, 1, 1}));
  EXPECT_FALSE(gps_time_from_utc({4048, 1, 1}, 0));
  EXPECT_FALSE(gps_time_from_utc({9999, 12, 31}, kNsPerDay, 1000));
  EXPECT_FALSE(gps_time_from_utc({2272, 4, 14}, 0));
  // The last day that fits, with the latest time of day and the largest offset.
  const auto last = gps_time_from_utc({2272, 4, 13}, kNsPerDay, 1000);
  ASSERT_TRUE(last);
  EXPECT_GT(*last, 0);
  EXPECT_EQ(utc_from_gps_time(*last, 1000).date, (UtcDate{2272, 4, 14}));
}

TEST(FormatsTime, WeekTowChecksRanges) {
  EXPECT_EQ(*gps_time_from_week_tow_ns(2168, 370'484 * kS), (2168 * kWeekS + 370'484) * kS);
  EXPECT_FALSE(gps_time_from_week_tow_ns(-1, 0));
  EXPECT_FALSE(gps_time_from_week_tow_ns(kMaxGpsWeek + 1, 0));
  EXPECT_FALSE(gps_time_from_week_tow_ns(2168, kWeekS * kS));
  EXPECT_FALSE(gps_time_from_week_tow_ns(2168, -1));
  EXPECT_TRUE(gps_time_from_week_tow_ns(2168, kWeekS * kS - 1));
}

// Guards the 10-bit week resolution: week 120 of a receiver that wraps at
// 1024 is week 2168 near 2024, never 1144.
TEST(FormatsTime, TenBitWeekRollover) {
  EXPECT_EQ(resolve_week_rollover(120, 2168), 2168);
  EXPECT_EQ(resolve_week_rollover(1023, 2048), 2047);
  EXPECT_EQ(resolve_week_rollover(0, 2048), 2048);
  EXPECT_EQ(resolve_week_rollover(500, 100), 500);   // the reference is earlier: unchanged
  EXPECT_EQ(resolve_week_rollover(2168, 120), 2168);  // a full week is never changed
}

TEST(FormatsTime, NmeaTimeOfDay) {
  std::int64_t ns = 0;
  ASSERT_TRUE(parse_time_of_day("093310.80", ns));
  EXPECT_EQ(ns, (9 * 3600 + 33 * 60 + 10) * kS + 800'000'000);
  ASSERT_TRUE(parse_time_of_day("235959", ns));
  EXPECT_EQ(ns, 86'399 * kS);
  ASSERT_TRUE(parse_time_of_day("235960.5", ns));  // leap second
  EXPECT_EQ(ns, 86'400 * kS + 500'000'000);
  ASSERT_TRUE(parse_time_of_day("000000.123456789", ns));
  EXPECT_EQ(ns, 123'456'789);
  for (const char* bad : {"", "12345", "240000", "126000", "123461", "1234a6", "123456.", "123456.x", "123456,0", "-23456"}) {
    EXPECT_FALSE(parse_time_of_day(bad, ns)) << bad;
  }
}

TEST(FormatsTime, NmeaAndIsoDates) {
  UtcDate d;
  ASSERT_TRUE(parse_ddmmyy("150124", d));
  EXPECT_EQ(d, (UtcDate{2024, 1, 15}));
  ASSERT_TRUE(parse_ddmmyy("060180", d));
  EXPECT_EQ(d, (UtcDate{1980, 1, 6}));
  EXPECT_FALSE(parse_ddmmyy("290223", d));
  EXPECT_FALSE(parse_ddmmyy("1501245", d));
  EXPECT_FALSE(parse_ddmmyy("15o124", d));
  EXPECT_EQ(parse_iso_date("2024-02-29"), (UtcDate{2024, 2, 29}));
  EXPECT_FALSE(parse_iso_date("2023-02-29"));
  EXPECT_FALSE(parse_iso_date("2024/02/29"));
}

// Guards the week of a seconds-of-week record (sbgCenter) taken from the record
// it is compared with: the overlapping week, the nearer one when a span reaches
// into the next week, and none when the spans cannot meet.
TEST(FormatsTime, WeekOverlapping) {
  constexpr core::GpsTimeNs s = core::kNsPerSecond, W = core::kSecondsPerWeek * s;
  // 100 s at TOW 100000 against week 2300 TOW 99990 … 100200.
  EXPECT_EQ(week_overlapping(100000 * s, 100100 * s, 2300 * W + 99990 * s, 2300 * W + 100200 * s), 2300);
  // A tow record ending just after the week's start overlaps the next week most.
  EXPECT_EQ(week_overlapping(604700 * s, 604799 * s, 2301 * W - 10 * s, 2301 * W + 50 * s), 2300);
  EXPECT_EQ(week_overlapping(0, 60 * s, 2301 * W - 10 * s, 2301 * W + 50 * s), 2301);
  // Half a week apart: no week makes them meet.
  EXPECT_EQ(week_overlapping(400000 * s, 400100 * s, 2300 * W + 100000 * s, 2300 * W + 100100 * s), std::nullopt);
  EXPECT_EQ(week_overlapping(10 * s, 5 * s, 0, W), std::nullopt);
}
