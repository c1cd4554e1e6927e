// Text tables: the sbgCenter export (Appendix D) and navcal's CSV.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/formats/record_reader.hpp"
#include "navcal/drivers/formats/sbg_text.hpp"

using namespace navcal;
using namespace navcal::drivers::formats;

namespace {
constexpr std::int64_t kS = 1'000'000'000;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

// Appendix D sample (shared/data/sample-lines.md).
const char* const kSbg[] = {
    "# Exporter with the sbgCenter application",
    "GPS Time (S)\tRoll\tPitch\tYaw\tLatitude\tLongitude\tAltitude MSL (m)",
    "910.540\t-1.773\t9.946\t154.857\t39.000000000\t116.000000000\t70.000",
    "910.550\t-1.728\t9.873\t154.853\t39.000000000\t116.000000000\t70.000",
};
}  // namespace

TEST(SbgText, ParsesTheAppendixDSample) {
  SbgTextParser p;
  EXPECT_FALSE(p.parse_line(kSbg[0]));
  EXPECT_FALSE(p.parse_line(kSbg[0]).fault);
  EXPECT_FALSE(p.parse_line(kSbg[1]).fault);
  EXPECT_TRUE(p.has_header());
  const auto a = p.parse_line(kSbg[2]);
  const auto b = p.parse_line(std::string(kSbg[3]) + "\r\n");
  ASSERT_TRUE(a) << to_string(a.fault.error);
  ASSERT_TRUE(b);
  EXPECT_EQ(a->t, 910'540'000'000LL);  // week 0 by default
  EXPECT_EQ(b->t - a->t, 10'000'000);  // 100 Hz
  EXPECT_NEAR(a->roll_rad / kDeg, -1.773, 1e-12);
  EXPECT_NEAR(a->pitch_rad / kDeg, 9.946, 1e-12);
  EXPECT_NEAR(a->heading_rad / kDeg, 154.857, 1e-12);
  EXPECT_NEAR(a->lat_rad / kDeg, 39.0, 1e-12);
  EXPECT_NEAR(a->lon_rad / kDeg, 116.0, 1e-12);
  EXPECT_DOUBLE_EQ(a->height_m, 70.0);
  EXPECT_FALSE(a->has_velocity());
}

TEST(SbgText, SpaceSeparatedReorderedColumnsAndAWeek) {
  SbgTextParser p(SbgTextOptions{2300});
  EXPECT_FALSE(p.parse_line("Yaw  Extra  GPS Time (S)  Latitude Longitude Altitude MSL (m) Velocity Down (m/s)").fault);
  const auto r = p.parse_line("-10.0 7 604000.25 -45.5 -170.25 12.5 0.5");
  ASSERT_TRUE(r) << to_string(r.fault.error) << " " << r.fault.field;
  EXPECT_EQ(r->t, (2300LL * 604800 + 604000) * kS + 250'000'000);
  EXPECT_NEAR(r->heading_rad / kDeg, 350.0, 1e-12);  // wrapped to [0, 360)
  EXPECT_NEAR(r->lat_rad / kDeg, -45.5, 1e-12);
  EXPECT_DOUBLE_EQ(r->v_enu_mps.z(), -0.5);
  EXPECT_TRUE(std::isnan(r->roll_rad));  // not in the export
}

TEST(SbgText, Rejections) {
  SbgTextParser p;
  p.parse_line(kSbg[1]);
  EXPECT_EQ(p.parse_line("910.540\t-1.773\t9.946").fault.error, ParseError::FieldCount);
  auto r = p.parse_line("910.540\t-1.773\tabc\t154.857\t39.0\t116.0\t70.0");
  EXPECT_EQ(r.fault.error, ParseError::BadNumber);
  EXPECT_EQ(r.fault.field, 3);
  EXPECT_EQ(r.fault.field_name, "Pitch");
  r = p.parse_line("910.540\t-1.773\t9.9\t154.857\t91.0\t116.0\t70.0");
  EXPECT_EQ(r.fault.error, ParseError::OutOfRange);
  EXPECT_EQ(r.fault.field_name, "Latitude");
  EXPECT_EQ(p.parse_line("\t-1.773\t9.9\t154.857\t39.0\t116.0\t70.0").fault.error, ParseError::MissingField);
  EXPECT_EQ(p.parse_line("inf\t-1.773\t9.9\t154.857\t39.0\t116.0\t70.0").fault.error, ParseError::BadNumber);

  SbgTextParser q;
  EXPECT_EQ(q.parse_line("Time\tRoll\tPitch").fault.error, ParseError::BadHeader);
  EXPECT_EQ(q.parse_line("910.540\t-1.773\t9.946").fault.error, ParseError::BadHeader);
}


TEST(SbgText, WidestHeaderAndATrailingTab) {
  // A header of kMaxColumns columns: a row of as many cells parses; the same
  // row with a trailing tab has one cell more than can be stored and is
  // refused (it once read past the field array).
  std::string header = "GPS Time (S)\tLatitude\tLongitude\tAltitude MSL (m)";
  std::string row = "910.540\t39.0\t116.0\t70.0";
  for (std::size_t i = 4; i < SbgTextParser::kMaxColumns; ++i) {
    header += "\tExtra " + std::to_string(i);
    row += "\t" + std::to_string(i);
  }
  SbgTextParser p;
  ASSERT_FALSE(p.parse_line(header).fault);
  ASSERT_TRUE(p.has_header());
  const auto ok = p.parse_line(row);
  ASSERT_TRUE(ok) << to_string(ok.fault.error);
  EXPECT_NEAR(ok->lat_rad / kDeg, 39.0, 1e-12);
  EXPECT_EQ(p.parse_line(row + "\t").fault.error, ParseError::FieldCount);

  // With fewer columns a trailing tab is only an empty last cell.
  SbgTextParser q;
  ASSERT_FALSE(q.parse_line(kSbg[1]).fault);
  EXPECT_TRUE(q.parse_line(std::string(kSbg[2]) + "\t"));
}
TEST(NavcalCsv, ReadsNavigationByHeaderName) {
  NavcalCsvParser p;
  EXPECT_FALSE(p.parse_line("# exported by navcal").fault);
  EXPECT_FALSE(p.parse_line("\xEF\xBB\xBFroll_deg, gps_tow_s ,gps_week,lat_deg,lon_deg,heading_deg,note").fault);
  EXPECT_EQ(p.kind(), CsvKind::Nav);
  const CsvRow r = p.parse_line("0.5,370484.125,2168,28.1,112.9,-90,hello\r\n");
  ASSERT_EQ(r.kind, CsvKind::Nav) << to_string(r.fault.error) << " " << r.fault.field;
  EXPECT_EQ(r.nav.t, (2168LL * 604800 + 370484) * kS + 125'000'000);
  EXPECT_NEAR(r.nav.roll_rad / kDeg, 0.5, 1e-12);
  EXPECT_NEAR(r.nav.heading_rad / kDeg, 270.0, 1e-12);
  EXPECT_TRUE(std::isnan(r.nav.height_m));
  const CsvRow empty_cells = p.parse_line("  ,370484.135,2168,,,,");
  ASSERT_EQ(empty_cells.kind, CsvKind::Nav);
  EXPECT_FALSE(empty_cells.nav.has_position());
}

TEST(NavcalCsv, Rejections) {
  NavcalCsvParser p;
  p.parse_line(kNavCsvHeader);
  const std::string ok_tail = ",28.1,112.9,36.0,0,0,0,10,1,2";
  struct Case {
    std::string line;
    ParseError error;
    int field;
  };
  const std::vector<Case> cases = {
      {"2168,604800.0" + ok_tail, ParseError::OutOfRange, 2},
      {"2168,-0.5" + ok_tail, ParseError::OutOfRange, 2},
      {"2168,12x" + ok_tail, ParseError::BadNumber, 2},
      {",12.0" + ok_tail, ParseError::MissingField, 1},
      {"2168.5,12.0" + ok_tail, ParseError::BadNumber, 1},
      {"-3,12.0" + ok_tail, ParseError::OutOfRange, 1},
      {"2168,12.0,128.1,112.9,36.0,0,0,0,10,1,2", ParseError::OutOfRange, 3},
      {"2168,12.0,28.1,112.9,nan,0,0,0,10,1,2", ParseError::BadNumber, 5},
      {"2168,12.0,28.1,112.9,36.0,0,0,0,10,91,2", ParseError::OutOfRange, 10},
      {"2168,12.0,28.1", ParseError::FieldCount, 0},
  };
  for (const auto& c : cases) {
    const CsvRow r = p.parse_line(c.line);
    EXPECT_EQ(r.kind, CsvKind::Unknown) << c.line;
    EXPECT_EQ(r.fault.error, c.error) << c.line << ": got " << to_string(r.fault.error);
    EXPECT_EQ(r.fault.field, c.field) << c.line;
  }
  NavcalCsvParser q;
  EXPECT_EQ(q.parse_line("week,tow,lat").fault.error, ParseError::BadHeader);
}

TEST(NavcalCsv, NavigationRoundTrip) {
  std::vector<core::NavEpoch> in(3);
  for (std::size_t i = 0; i < in.size(); ++i) {
    core::NavEpoch& e = in[i];
    e.t = (2168LL * 604800 + 604799) * kS + static_cast<std::int64_t>(i) * 500'000'001;  // crosses a week
    e.lat_rad = core::deg_to_rad(28.123456789);
    e.lon_rad = core::deg_to_rad(-112.987654321);
    e.height_m = 36.0625;
    e.v_enu_mps = {0.0183, -0.0231, 1.5};
    e.heading_rad = core::deg_to_rad(359.9999999);
    e.pitch_rad = core::deg_to_rad(-0.452);
    e.roll_rad = core::deg_to_rad(0.079);
  }
  in[2].height_m = core::NavEpoch::kNaN;
  std::ostringstream os;
  write_nav_csv(os, in);
  const std::string text = os.str();
  EXPECT_EQ(text.substr(0, kNavCsvHeader.size()), kNavCsvHeader);
  EXPECT_NE(text.find("\n2168,604799.000,28.1234567890,-112.9876543210,36.0625,0.0183,-0.0231,1.5000,359.9999999,-0.4520000,0.0790000\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("\n2169,0.000000002,"), std::string::npos) << text;  // week carry, exact ns
  NavcalCsvParser p;
  std::istringstream is(text);
  std::string line;
  std::vector<core::NavEpoch> out;
  while (std::getline(is, line)) {
    const CsvRow r = p.parse_line(line);
    ASSERT_FALSE(r.fault) << line;
    if (r.kind == CsvKind::Nav) out.push_back(r.nav);
  }
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(out[i].t, in[i].t);
    EXPECT_NEAR(out[i].lat_rad, in[i].lat_rad, 1e-12);
    EXPECT_NEAR(out[i].heading_rad, in[i].heading_rad, 1e-12);
    EXPECT_NEAR(out[i].v_enu_mps.y(), in[i].v_enu_mps.y(), 1e-12);
  }
  EXPECT_TRUE(std::isnan(out[2].height_m));
}

// Guards the solution column: written when the record carries solution types and
// read back to the same NavSolution (so the outage analysis finds its cut in a
// converted record); a record without it (the truth, older files) keeps the
// original header and reads as Unknown; an unknown name is refused naming the field.
TEST(NavcalCsv, SolutionColumn) {
  using S = core::NavSolution;
  const std::vector<S> kinds = {S::None, S::Single, S::Dgnss, S::RtkFloat, S::RtkFixed, S::InertialOnly, S::Unknown};
  std::vector<core::NavEpoch> in(kinds.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    in[i].t = (2168LL * 604800 + 1000) * kS + static_cast<std::int64_t>(i) * kS;
    in[i].lat_rad = core::deg_to_rad(28.1);
    in[i].lon_rad = core::deg_to_rad(112.9);
    in[i].height_m = 36.0;
    in[i].solution = kinds[i];
  }
  std::ostringstream os;
  write_nav_csv(os, in);
  const std::string text = os.str();
  EXPECT_EQ(text.substr(0, text.find('\n')), kNavCsvSolutionHeader);
  EXPECT_NE(text.find(",inertial\n"), std::string::npos) << text;
  EXPECT_NE(text.find(",rtk-float\n"), std::string::npos) << text;
  const ParsedRecord r = read_record(text, Format::Auto);
  ASSERT_EQ(r.format, Format::Csv);
  ASSERT_EQ(r.nav.size(), in.size()) << r.summary();
  for (std::size_t i = 0; i < in.size(); ++i) EXPECT_EQ(r.nav[i].solution, kinds[i]) << i;

  // Without solutions: the header of before, and such a file reads as Unknown.
  for (auto& e : in) e.solution = S::Unknown;
  std::ostringstream plain;
  write_nav_csv(plain, in);
  EXPECT_EQ(plain.str().substr(0, plain.str().find('\n')), kNavCsvHeader);
  const ParsedRecord old = read_record(std::string(kNavCsvHeader) + "\n2168,1.0,28,112,36,0,0,0,10,1,2\n");
  ASSERT_EQ(old.nav.size(), 1u);
  EXPECT_EQ(old.nav[0].solution, S::Unknown);

  // A column in any place, names checked.
  NavcalCsvParser p;
  p.parse_line("gps_week,solution,gps_tow_s,height_m");
  EXPECT_EQ(p.parse_line("2168,rtk-fixed,5.0,36").nav.solution, S::RtkFixed);
  EXPECT_EQ(p.parse_line("2168,,6.0,36").nav.solution, S::Unknown);
  const CsvRow bad = p.parse_line("2168,RTK fixed,7.0,36");
  EXPECT_EQ(bad.kind, CsvKind::Unknown);
  EXPECT_EQ(bad.fault.error, ParseError::OutOfRange);
  EXPECT_EQ(bad.fault.field, 2);
  EXPECT_EQ(bad.fault.field_name, "solution");
}

TEST(NavcalCsv, ImuRoundTrip) {
  core::ImuSample s;
  s.device_time_ns = (2411LL * 604800 + 288621) * kS + 420'000'000;
  s.gyro_radps = {core::dps_to_radps(-0.2133), core::dps_to_radps(15.041067 / 3600), 0.0};
  s.accel_mps2 = {-0.0056 * 9.80665, 0.0147 * 9.80665, 0.9988 * 9.80665};
  std::ostringstream os;
  write_imu_csv(os, std::vector<core::ImuSample>{s});
  const std::string text = os.str();
  EXPECT_EQ(text.substr(0, kImuCsvHeader.size()), kImuCsvHeader);
  NavcalCsvParser p;
  p.parse_line(kImuCsvHeader);
  EXPECT_EQ(p.kind(), CsvKind::Imu);
  const CsvRow r = p.parse_line(text.substr(kImuCsvHeader.size() + 1));
  ASSERT_EQ(r.kind, CsvKind::Imu) << to_string(r.fault.error);
  EXPECT_EQ(r.imu.device_time_ns, s.device_time_ns);
  EXPECT_NEAR(r.imu.gyro_radps.x(), s.gyro_radps.x(), 1e-11);
  EXPECT_NEAR(r.imu.gyro_radps.y(), s.gyro_radps.y(), 1e-11);
  EXPECT_NEAR(r.imu.accel_mps2.z(), s.accel_mps2.z(), 1e-9);
}

TEST(NavcalCsv, WritingATimeBeforeTheEpochThrows) {
  core::NavEpoch e;
  e.t = -1;
  std::string out;
  EXPECT_THROW(append_nav_csv_row(out, e), std::invalid_argument);
}
