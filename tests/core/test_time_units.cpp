// GPS week/TOW time tags (time.hpp) and the unit factors of units.hpp.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "navcal/core/time.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {
namespace {

// Guards: week/TOW → ns → week/TOW is lossless at ns resolution, including the
// first and last representable TOW of a week and week 0.
TEST(GpsTime, WeekTowRoundTrip) {
  struct Case {
    int week;
    double tow_s;
  };
  for (const Case c : {Case{0, 0.0}, Case{0, 1.5}, Case{2200, 345600.123456789}, Case{2345, 604799.999999999},
                       Case{1024, 0.000000001}}) {
    const GpsTimeNs t = gps_time_from_week_tow(c.week, c.tow_s);
    const GpsWeekTow back = week_tow_from_gps_time(t);
    EXPECT_EQ(back.week, c.week) << "tow " << c.tow_s;
    EXPECT_NEAR(back.tow_s, c.tow_s, 1e-9) << "week " << c.week;
    EXPECT_EQ(gps_time_from_week_tow(back.week, back.tow_s), t);
  }
}

// Guards: the epoch and the week length (a week is 604800 s of ns, not 86400·7
// computed in a narrow type).
TEST(GpsTime, KnownValues) {
  EXPECT_EQ(gps_time_from_week_tow(0, 0.0), 0);
  EXPECT_EQ(gps_time_from_week_tow(1, 0.0), 604'800LL * 1'000'000'000LL);
  EXPECT_EQ(gps_time_from_week_tow(2000, 1.0), 2000LL * 604'800'000'000'000LL + 1'000'000'000LL);
  EXPECT_DOUBLE_EQ(seconds_between(gps_time_from_week_tow(2000, 10.0), gps_time_from_week_tow(2001, 5.0)),
                   604'795.0);
}

// Guards: invalid week / TOW values are rejected rather than silently wrapped.
TEST(GpsTime, RejectsBadInput) {
  EXPECT_THROW(gps_time_from_week_tow(-1, 0.0), std::invalid_argument);
  EXPECT_THROW(gps_time_from_week_tow(0, -0.001), std::invalid_argument);
  EXPECT_THROW(gps_time_from_week_tow(0, 604800.0), std::invalid_argument);
  EXPECT_THROW(gps_time_from_week_tow(0, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_THROW(gps_time_from_week_tow(0, std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_THROW(week_tow_from_gps_time(-1), std::invalid_argument);
}

// Guards: a week number whose ns count does not fit in int64 must be rejected
// instead of overflowing (signed overflow is undefined behaviour).
TEST(GpsTime, RejectsWeekBeyondInt64) {
  EXPECT_THROW(gps_time_from_week_tow(std::numeric_limits<int>::max(), 0.0), std::invalid_argument);
  EXPECT_NO_THROW(gps_time_from_week_tow(15000, 0.0));
}

// Guards: the earth-rate constant and the °/h, °/s, arc-second, ARW and ppm factors.
TEST(Units, Conversions) {
  EXPECT_NEAR(radps_to_dph(kEarthRate_radps), 15.041067, 1e-6);
  EXPECT_NEAR(dph_to_radps(15.041067), kEarthRate_radps, 1e-12);
  EXPECT_DOUBLE_EQ(deg_to_rad(180.0), kPi);
  EXPECT_NEAR(rad_to_deg(deg_to_rad(123.456)), 123.456, 1e-12);
  EXPECT_NEAR(dps_to_radps(1.0), 0.017453292519943295, 1e-15);
  EXPECT_NEAR(radps_to_dps(dps_to_radps(-250.0)), -250.0, 1e-12);
  EXPECT_NEAR(arcsec_to_rad(3600.0), deg_to_rad(1.0), 1e-15);
  EXPECT_NEAR(rad_to_arcsec(arcsec_to_rad(5.0)), 5.0, 1e-12);
  EXPECT_NEAR(arcsec_to_rad(1.0), 4.84813681109536e-6, 1e-18);
  // 1 °/√h = (π/180) rad / √(3600 s) = 2.908882e-4 rad/√s.
  EXPECT_NEAR(dpsh_to_radpssqrt(1.0), 2.908882086657216e-4, 1e-15);
  EXPECT_NEAR(radpssqrt_to_dpsh(dpsh_to_radpssqrt(0.15)), 0.15, 1e-14);
  EXPECT_DOUBLE_EQ(ratio_to_ppm(1e-6), 1.0);
  EXPECT_DOUBLE_EQ(ppm_to_ratio(250.0), 250e-6);
  EXPECT_DOUBLE_EQ(kStandardGravity_mps2, 9.80665);
}

}  // namespace
}  // namespace navcal::core
