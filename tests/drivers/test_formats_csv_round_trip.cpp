// fixed_round_trip and nav_csv_round_trip against the text they stand for: the
// navcal CSV writer and reader, bit for bit.
#include <gtest/gtest.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"

namespace {

using namespace navcal;
using namespace navcal::drivers::formats;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

/// The definition: to_chars fixed into the writer's 64 characters (an empty
/// cell, NaN, when it does not fit), "-0.00" written as "0.00", from_chars back.
double through_text(double v, int decimals) {
  char buf[64];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  if (ec != std::errc()) return kNaN;
  std::string_view s(buf, static_cast<std::size_t>(p - buf));
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string_view::npos) s.remove_prefix(1);
  double back = 0;
  std::from_chars(s.data(), s.data() + s.size(), back);
  return back;
}

TEST(CsvRoundTrip, FixedEqualsTheTextForRandomValuesOfEveryMagnitude) {
  std::mt19937_64 rng(20261221);
  std::uniform_real_distribution<double> exponent(-14.0, 17.0), unit(-1.0, 1.0);
  int checked = 0;
  for (int decimals = 0; decimals <= 15; ++decimals)
    for (int i = 0; i < 40000; ++i) {
      const double v = unit(rng) * std::pow(10.0, exponent(rng));
      const double fast = fixed_round_trip(v, decimals), text = through_text(v, decimals);
      ASSERT_TRUE(same_bits(fast, text)) << "v=" << v << " decimals=" << decimals << ": " << fast << " vs " << text;
      ++checked;
    }
  EXPECT_EQ(checked, 16 * 40000);
}

TEST(CsvRoundTrip, FixedEqualsTheTextAtTiesNearTiesZerosAndLimits) {
  std::vector<double> values = {0.0, -0.0, 0.5, -0.5, 1.5, 2.5, -2.5, 0.125, 0.375, 0.03125, -0.03125, 1.03125,
                                0x1p-30, -0x1p-30, 1e-300, -1e-300, 4e-5, -4e-5, 5e-5, -5e-5, 6e-5, -6e-5,
                                359.99999995, 359.999999949999, 89.99999999995, 0x1p52, -0x1p52, 0x1p53 + 2, 1e22, 1e300,
                                -1e300, std::numeric_limits<double>::max(), std::numeric_limits<double>::denorm_min()};
  // Exact binary ties at 4, 7 and 10 decimals: (2m+1)/2 units of 10^-d that are dyadic.
  for (int m = 0; m < 200; ++m) {
    values.push_back((2.0 * m + 1.0) * 625.0 / 20000.0);
    values.push_back(-(2.0 * m + 1.0) * 0x1p-7);
    values.push_back(std::ldexp(2.0 * m + 1.0, -11));
  }
  // The neighbours of every value, one and two units in the last place either side.
  const std::size_t n = values.size();
  for (std::size_t i = 0; i < n; ++i) {
    double up = values[i], down = values[i];
    for (int k = 0; k < 2; ++k) {
      up = std::nextafter(up, kInf);
      down = std::nextafter(down, -kInf);
      values.push_back(up);
      values.push_back(down);
    }
  }
  for (const double v : values)
    for (int decimals = 0; decimals <= 15; ++decimals) {
      if (!std::isfinite(v)) continue;
      const double fast = fixed_round_trip(v, decimals), text = through_text(v, decimals);
      ASSERT_TRUE(same_bits(fast, text)) << "v=" << v << " decimals=" << decimals << ": " << fast << " vs " << text;
    }
  EXPECT_FALSE(std::signbit(fixed_round_trip(-1e-9, 4))) << "\"-0.0000\" is written as \"0.0000\"";
  EXPECT_TRUE(std::isnan(fixed_round_trip(kNaN, 4)));
  EXPECT_EQ(fixed_round_trip(kInf, 4), kInf);
  EXPECT_EQ(fixed_round_trip(-kInf, 4), -kInf);
  EXPECT_TRUE(std::isnan(fixed_round_trip(1e60, 4))) << "60 digits do not fit the writer's cell";
  EXPECT_THROW(fixed_round_trip(1.0, 16), std::invalid_argument);
  EXPECT_THROW(fixed_round_trip(1.0, -1), std::invalid_argument);
}

/// The definition: one row through the writer and the reader (with a header).
std::optional<core::NavEpoch> through_csv(const core::NavEpoch& e, bool solution_column) {
  std::string row;
  try {
    append_nav_csv_row(row, e, solution_column);
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
  NavcalCsvParser p;
  p.parse_line(solution_column ? kNavCsvSolutionHeader : kNavCsvHeader);
  const CsvRow r = p.parse_line(row);
  if (r.kind != CsvKind::Nav) return std::nullopt;
  return r.nav;
}

void expect_same_epoch(const core::NavEpoch& a, const core::NavEpoch& b, const std::string& what) {
  EXPECT_EQ(a.t, b.t) << what;
  for (const auto& [x, y, name] : {std::tuple{a.lat_rad, b.lat_rad, "lat"}, {a.lon_rad, b.lon_rad, "lon"},
                                   {a.height_m, b.height_m, "height"}, {a.v_enu_mps.x(), b.v_enu_mps.x(), "ve"},
                                   {a.v_enu_mps.y(), b.v_enu_mps.y(), "vn"}, {a.v_enu_mps.z(), b.v_enu_mps.z(), "vu"},
                                   {a.heading_rad, b.heading_rad, "heading"}, {a.pitch_rad, b.pitch_rad, "pitch"},
                                   {a.roll_rad, b.roll_rad, "roll"}, {a.pdop, b.pdop, "pdop"}})
    EXPECT_TRUE(same_bits(x, y)) << what << ": " << name << " " << x << " vs " << y;
  EXPECT_EQ(a.solution, b.solution) << what;
  EXPECT_EQ(a.satellites, b.satellites) << what;
  EXPECT_EQ(a.host_steady_ns, b.host_steady_ns) << what;
  EXPECT_EQ(a.host_system_ns, b.host_system_ns) << what;
}

TEST(CsvRoundTrip, NavEpochEqualsTheWriterAndReaderForRandomEpochs) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto pick = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  constexpr std::int64_t kWeekNs = 604800LL * 1'000'000'000LL;
  int rejected = 0;
  for (int i = 0; i < 100000; ++i) {
    core::NavEpoch e;
    e.t = static_cast<std::int64_t>(pick(0.0, 10000.0 * static_cast<double>(kWeekNs)));
    if (i % 7 == 0) e.t = (e.t / 1'000'000) * 1'000'000;  // ms tags, trailing zeros trimmed
    e.lat_rad = core::deg_to_rad(pick(-90.0, 90.0));
    e.lon_rad = core::deg_to_rad(pick(-180.0, 180.0));
    e.height_m = i % 97 == 0 ? pick(-1e13, 1e13) : pick(-500.0, 20000.0);
    e.v_enu_mps = {pick(-300, 300), pick(-300, 300), pick(-50, 50)};
    e.heading_rad = core::deg_to_rad(i % 13 == 0 ? 360.0 - pick(0.0, 1e-7) : pick(-720.0, 720.0));
    e.pitch_rad = core::deg_to_rad(pick(-90.0, 90.0));
    e.roll_rad = core::deg_to_rad(pick(-180.0, 180.0));
    e.solution = static_cast<core::NavSolution>(i % 7);
    e.satellites = i % 30;
    e.pdop = 1.5;
    e.host_steady_ns = i;
    if (i % 11 == 0) e.v_enu_mps.setConstant(kNaN);
    if (i % 17 == 0) e.heading_rad = kNaN;
    if (i % 19 == 0) e.lat_rad = core::deg_to_rad(90.0 + pick(0.0, 1e-9));  // out of range, or 90 after rounding
    if (i % 23 == 0) e.pitch_rad = core::deg_to_rad(-90.0 - pick(0.0, 1e-6));
    if (i % 29 == 0) e.roll_rad = kInf;
    if (i % 31 == 0) e.t = -1 - static_cast<std::int64_t>(pick(0.0, 1e9));
    if (i % 37 == 0) e.t = 10000 * kWeekNs + static_cast<std::int64_t>(pick(0.0, 1e12));
    // write_nav_csv writes the solution column when an epoch carries a solution type.
    const bool column = e.solution != core::NavSolution::Unknown || i % 2 == 0;
    const auto fast = nav_csv_round_trip(e), text = through_csv(e, column);
    ASSERT_EQ(fast.has_value(), text.has_value()) << "epoch " << i;
    if (!fast) {
      ++rejected;
      continue;
    }
    expect_same_epoch(*fast, *text, "epoch " + std::to_string(i));
    if (::testing::Test::HasFailure()) return;
  }
  EXPECT_GT(rejected, 5000);  // the out-of-range cases above were met
  EXPECT_LT(rejected, 20000);
}

TEST(CsvRoundTrip, NavEpochOfARealisticRunEqualsTheWholeFile) {
  // A 200 Hz run in one piece: header + rows through write_nav_csv and the reader.
  std::vector<core::NavEpoch> run;
  for (int i = 0; i < 20000; ++i) {
    core::NavEpoch e;
    const double s = i * 0.005;
    e.t = 2'300LL * 604800LL * 1'000'000'000LL + 345'600LL * 1'000'000'000LL + i * 5'000'000LL;
    e.lat_rad = core::deg_to_rad(34.2 + 1e-5 * s);
    e.lon_rad = core::deg_to_rad(108.9 + 1.3e-5 * s);
    e.height_m = 400.0 + 0.01 * std::sin(s);
    e.v_enu_mps = {10.0 * std::cos(0.1 * s), 10.0 * std::sin(0.1 * s), 0.001 * s};
    e.heading_rad = 0.1 * s;
    e.pitch_rad = 0.01 * std::sin(s);
    e.roll_rad = -0.02 * std::cos(s);
    e.solution = core::NavSolution::RtkFixed;
    run.push_back(e);
  }
  std::string text(kNavCsvSolutionHeader);
  text += '\n';
  for (const auto& e : run) append_nav_csv_row(text, e, true);
  NavcalCsvParser p;
  std::size_t k = 0, start = 0;
  for (std::size_t nl; (nl = text.find('\n', start)) != std::string::npos; start = nl + 1) {
    const CsvRow r = p.parse_line(std::string_view(text).substr(start, nl - start));
    if (r.kind != CsvKind::Nav) continue;
    const auto fast = nav_csv_round_trip(run[k]);
    ASSERT_TRUE(fast) << k;
    expect_same_epoch(*fast, r.nav, "row " + std::to_string(k));
    ++k;
  }
  EXPECT_EQ(k, run.size());
}

}  // namespace
