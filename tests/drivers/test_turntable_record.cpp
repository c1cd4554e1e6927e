// The turntable raw record parser (the `navcal analyze imu` layout): columns by
// header name, edge units to SI, and all-or-nothing errors naming line and column.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/turntable_record.hpp"

using namespace navcal;
using drivers::formats::parse_turntable_record;
using drivers::formats::TurntableRecordError;

namespace {

const char* kHeader =
    "time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps,gyro_y_dps,gyro_z_dps,"
    "accel_x_mps2,accel_y_mps2,accel_z_mps2\n";

TurntableRecordError error_of(const std::string& text) {
  try {
    parse_turntable_record(text, "R.csv");
  } catch (const TurntableRecordError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted:\n" << text;
  return TurntableRecordError("R.csv", 0, "", "accepted");
}

}  // namespace

// Guards: values arrive in SI with the right fields, in file order.
TEST(TurntableRecord, ParsesTheExportLayoutIntoSi) {
  const std::string text = std::string(kHeader) +
                           "0,sf-1,rate,+z,0,10,10.0015,0.001,-0.002,0.01,0.02,9.8\n"
                           "0.01,sf-1,rate,+z,0,10,10.0016,0.001,-0.002,0.01,0.02,9.8\n"
                           "5,bias-2,four_position,-x,90,0,0.0001,0,0,-9.8,0,0\n";
  const auto rows = parse_turntable_record(text, "R.csv");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].step, "sf-1");
  EXPECT_EQ(rows[0].test, core::TurntableTest::Rate);
  EXPECT_EQ(rows[0].orientation, core::AxisUp::PlusZ);
  EXPECT_DOUBLE_EQ(rows[0].rate_radps, core::dps_to_radps(10));
  EXPECT_DOUBLE_EQ(rows[0].gyro_radps.x(), core::dps_to_radps(10.0015));
  EXPECT_DOUBLE_EQ(rows[0].accel_mps2.z(), 9.8);
  EXPECT_DOUBLE_EQ(rows[1].time_s, 0.01);
  EXPECT_EQ(rows[2].test, core::TurntableTest::FourPosition);
  EXPECT_EQ(rows[2].orientation, core::AxisUp::MinusX);
  EXPECT_DOUBLE_EQ(rows[2].heading_rad, core::deg_to_rad(90));
}

// Guards: columns are found by name, in any order, extra columns skipped, CRLF and
// comment lines accepted.
TEST(TurntableRecord, ColumnsByNameInAnyOrder) {
  const std::string text =
      "# exported by a lab tool\r\n"
      "step,time_s,extra,test,orientation,rate_dps,heading_deg,accel_z_mps2,accel_y_mps2,accel_x_mps2,"
      "gyro_z_dps,gyro_y_dps,gyro_x_dps\r\n"
      "s1,1.5,ignored,static,+y,0,45,3,2,1,0.3,0.2,0.1\r\n";
  const auto rows = parse_turntable_record(text, "R.csv");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_DOUBLE_EQ(rows[0].time_s, 1.5);
  EXPECT_EQ(rows[0].orientation, core::AxisUp::PlusY);
  EXPECT_DOUBLE_EQ(rows[0].heading_rad, core::deg_to_rad(45));
  EXPECT_DOUBLE_EQ(rows[0].accel_mps2.x(), 1.0);
  EXPECT_DOUBLE_EQ(rows[0].accel_mps2.z(), 3.0);
  EXPECT_DOUBLE_EQ(rows[0].gyro_radps.x(), core::dps_to_radps(0.1));
}

// Guards: every kind of damage stops the parse and names line and column.
TEST(TurntableRecord, ErrorsNameLineAndColumn) {
  const std::string h = kHeader;
  auto e = error_of(h + "0,s,rate,+z,0,10,abc,0,0,0,0,9.8\n");
  EXPECT_EQ(e.line(), 2u);
  EXPECT_EQ(e.column(), "gyro_x_dps");
  EXPECT_NE(std::string(e.what()).find("R.csv"), std::string::npos) << e.what();
  e = error_of(h + "0,s,rate,+z,0,10,nan,0,0,0,0,9.8\n");
  EXPECT_EQ(e.column(), "gyro_x_dps");
  e = error_of(h + "0,s,spin,+z,0,10,1,0,0,0,0,9.8\n");
  EXPECT_EQ(e.column(), "test");
  e = error_of(h + "0,s,rate,up,0,10,1,0,0,0,0,9.8\n");
  EXPECT_EQ(e.column(), "orientation");
  e = error_of(h + "0,s,rate,+z,0,10,1,0,0,0,9.8\n");
  EXPECT_EQ(e.line(), 2u);
  e = error_of(h + "1,s,rate,+z,0,10,1,0,0,0,0,9.8\n0.5,s,rate,+z,0,10,1,0,0,0,0,9.8\n");
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.column(), "time_s");
  e = error_of(h + "0,s,rate,+z,0,10,1,0,0,0,0,9.8\n1,s,rate,-z,0,10,1,0,0,0,0,9.8\n");
  EXPECT_EQ(e.line(), 3u);
  e = error_of("time_s,step,test\n0,s,rate\n");
  EXPECT_NE(std::string(e.what()).find("orientation"), std::string::npos) << e.what();
}

// Guards: a header-only record is empty, not an error; the stream form agrees.
TEST(TurntableRecord, EmptyRecordAndStream) {
  EXPECT_TRUE(parse_turntable_record(kHeader, "R.csv").empty());
  std::istringstream in(std::string(kHeader) + "0,s,rate,+z,0,10,1,0,0,0,0,9.8\n");
  EXPECT_EQ(drivers::formats::read_turntable_record(in, "R.csv").size(), 1u);
}

TEST(TurntableRecord, WrittenRecordParsesBackToTheSameRows) {
  std::vector<core::TurntableRow> rows;
  rows.push_back({0.005, "four-0", core::TurntableTest::FourPosition, core::AxisUp::PlusZ, core::deg_to_rad(90.0), 0.0,
                  Eigen::Vector3d(1.234567890123e-5, -7.3e-6, 6.1e-5), Eigen::Vector3d(0.0123, -0.0049, 9.80123456789)});
  rows.push_back({0.010, "four-0", core::TurntableTest::FourPosition, core::AxisUp::PlusZ, core::deg_to_rad(90.0), 0.0,
                  Eigen::Vector3d(1.1e-5, -7.0e-6, 6.0e-5), Eigen::Vector3d(0.0121, -0.0048, 9.8012)});
  rows.push_back({12.5, "rate-3", core::TurntableTest::Rate, core::AxisUp::MinusY, 0.0, core::dps_to_radps(-100.0),
                  Eigen::Vector3d(0.0, -1.7453, 0.0), Eigen::Vector3d(0.0, 0.0, 9.8)});
  std::ostringstream out;
  drivers::formats::write_turntable_record(out, rows);
  EXPECT_EQ(out.str().substr(0, out.str().find('\n')), drivers::formats::turntable_record_header());
  const auto back = parse_turntable_record(out.str(), "written.csv");
  ASSERT_EQ(back.size(), rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(back[i].time_s, rows[i].time_s);
    EXPECT_EQ(back[i].step, rows[i].step);
    EXPECT_EQ(back[i].test, rows[i].test);
    EXPECT_EQ(back[i].orientation, rows[i].orientation);
    // Degrees at the edge: equal to a few ulps of the radian values.
    EXPECT_NEAR(back[i].heading_rad, rows[i].heading_rad, 1e-15);
    EXPECT_NEAR(back[i].rate_radps, rows[i].rate_radps, 1e-15);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(back[i].gyro_radps[k], rows[i].gyro_radps[k], 4e-16 * std::max(1.0, std::abs(rows[i].gyro_radps[k])));
      EXPECT_EQ(back[i].accel_mps2[k], rows[i].accel_mps2[k]);  // written as is: exact
    }
  }
  core::TurntableRow bad = rows[0];
  bad.step = "four,0";
  EXPECT_THROW(drivers::formats::format_turntable_row(bad), std::invalid_argument);
}
