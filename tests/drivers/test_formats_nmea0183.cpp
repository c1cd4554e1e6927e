// NMEA 0183 sentences, $GPFPD, and the epoch assembler.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"

using namespace navcal;
using namespace navcal::drivers::formats;

namespace {

// Golden vectors (shared/data/sample-lines.md): real lines, checksums verified.
const std::string kGga = "$GPGGA,093310.80,2810.7292,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,*49";
const std::string kGpfpd =
    "$GPFPD,2168,370484.000,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04*4E";

constexpr std::int64_t kS = 1'000'000'000;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string framed(const std::string& body) {
  std::string s = nmea_frame(body);
  s.resize(s.size() - 2);  // without "\r\n"
  return s;
}

std::int64_t tod(int h, int m, double s) { return (h * 3600LL + m * 60LL) * kS + std::llround(s * 1e9); }

}  // namespace

TEST(NmeaGga, ParsesTheSampleLine) {
  const auto r = parse_gga(kGga);
  ASSERT_TRUE(r) << to_string(r.fault.error);
  const NmeaGga& g = *r.value;
  EXPECT_EQ(g.utc_ns_of_day, tod(9, 33, 10.8));
  EXPECT_NEAR(g.lat_rad / kDeg, 28.0 + 10.7292 / 60.0, 1e-12);
  EXPECT_NEAR(g.lon_rad / kDeg, 112.0 + 56.4415 / 60.0, 1e-12);
  EXPECT_EQ(g.quality, 1);
  EXPECT_EQ(g.satellites, 13);
  EXPECT_DOUBLE_EQ(g.hdop, 52.7);
  EXPECT_DOUBLE_EQ(g.altitude_msl_m, 61.31);
  EXPECT_DOUBLE_EQ(g.geoid_separation_m, -16.80);
  EXPECT_TRUE(std::isnan(g.dgps_age_s));
}

TEST(NmeaGga, AnyTalkerAndHemispheres) {
  for (const char* talker : {"GN", "GL", "GB", "BD", "GA"}) {
    const auto r = parse_gga(framed(std::string(talker) + "GGA,000001.00,3351.0000,S,15112.0000,W,4,20,0.6,10.0,M,20.0,M,1.2,0001"));
    ASSERT_TRUE(r) << talker << ": " << to_string(r.fault.error);
    EXPECT_NEAR(r.value->lat_rad / kDeg, -(33.0 + 51.0 / 60.0), 1e-12);
    EXPECT_NEAR(r.value->lon_rad / kDeg, -(151.0 + 12.0 / 60.0), 1e-12);
    EXPECT_EQ(solution_from_gga_quality(r.value->quality), core::NavSolution::RtkFixed);
    EXPECT_DOUBLE_EQ(r.value->dgps_age_s, 1.2);
  }
}

TEST(NmeaGga, NoFixHasEmptyPositionAndIsNotAnError) {
  const auto r = parse_gga(framed("GPGGA,120000.00,,,,,0,00,99.99,,,,,,"));
  ASSERT_TRUE(r) << to_string(r.fault.error);
  EXPECT_EQ(r.value->quality, 0);
  EXPECT_TRUE(std::isnan(r.value->lat_rad));
}

TEST(NmeaGga, RejectionsNameTheField) {
  struct Case {
    std::string line;
    ParseError error;
    int field;
    const char* why;
  };
  const std::vector<Case> cases = {
      {kGga.substr(0, kGga.size() - 1) + "8", ParseError::BadChecksum, 0, "checksum off by one"},
      {kGga.substr(0, 40), ParseError::NoChecksum, 0, "truncated line"},
      {framed("GPGGA,093310.80,2810.7292,N,11256.4415,E,1,13"), ParseError::FieldCount, 0, "missing fields"},
      {framed("GPGGA,093310.80,28x0.7292,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::BadNumber, 2, "non-numeric latitude"},
      {framed("GPGGA,093310.80,nan,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::BadNumber, 2, "NaN latitude"},
      {framed("GPGGA,093310.80,2810.7292,N,inf,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::BadNumber, 4, "infinite longitude"},
      {framed("GPGGA,093310.80,9100.0000,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::OutOfRange, 2, "latitude 91°"},
      {framed("GPGGA,093310.80,2860.0000,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::OutOfRange, 2, "60 minutes"},
      {framed("GPGGA,093310.80,2810.7292,X,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::OutOfRange, 3, "hemisphere X"},
      {framed("GPGGA,093310.80,2810.7292,N,18100.0000,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::OutOfRange, 4, "longitude 181°"},
      {framed("GPGGA,,2810.7292,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::MissingField, 1, "no time"},
      {framed("GPGGA,253310.80,2810.7292,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,"), ParseError::BadNumber, 1, "hour 25"},
      {framed("GPGGA,093310.80,2810.7292,N,11256.4415,E,,13,52.7,61.31,M,-16.80,M,,"), ParseError::MissingField, 6, "no quality"},
      {framed("GPGGA,093310.80,2810.7292,N,11256.4415,E,1,13,52.7,61.3.1,M,-16.80,M,,"), ParseError::BadNumber, 9, "altitude"},
      {framed("GPRMC,093310.80,A"), ParseError::WrongSentence, 0, "other sentence"},
  };
  for (const auto& c : cases) {
    const auto r = parse_gga(c.line);
    EXPECT_FALSE(r) << c.why;
    EXPECT_EQ(r.fault.error, c.error) << c.why << ": got " << to_string(r.fault.error);
    EXPECT_EQ(r.fault.field, c.field) << c.why;
  }
  EXPECT_EQ(parse_gga(framed("GPGGA,093310.80,nan,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,")).fault.field_name, "latitude");
}

TEST(NmeaRmc, SpeedCourseDateMode) {
  const auto r = parse_rmc(framed("GNRMC,093310.80,A,2810.7292,N,11256.4415,E,10.0,90.0,150124,,,D"));
  ASSERT_TRUE(r) << to_string(r.fault.error) << " field " << r.fault.field;
  EXPECT_TRUE(r.value->valid);
  EXPECT_NEAR(r.value->speed_mps, 10.0 * 1852.0 / 3600.0, 1e-12);
  EXPECT_NEAR(r.value->course_rad, 90.0 * kDeg, 1e-15);
  ASSERT_TRUE(r.value->date);
  EXPECT_EQ(*r.value->date, (UtcDate{2024, 1, 15}));
  EXPECT_EQ(r.value->mode, 'D');
  // NMEA 2.0 (no mode) and 4.1 (nav status) layouts.
  EXPECT_TRUE(parse_rmc(framed("GPRMC,093310.80,A,2810.7292,N,11256.4415,E,0.0,,150124,,")));
  EXPECT_TRUE(parse_rmc(framed("GPRMC,093310.80,A,2810.7292,N,11256.4415,E,0.0,,150124,,,A,V")));
  // Void fix without position.
  const auto v = parse_rmc(framed("GPRMC,093310.80,V,,,,,,,150124,,,N"));
  ASSERT_TRUE(v);
  EXPECT_FALSE(v->valid);
  EXPECT_EQ(parse_rmc(framed("GPRMC,093310.80,A,2810.7292,N,11256.4415,E,10.0,90.0,320124,,,D")).fault.field, 9);
  EXPECT_EQ(parse_rmc(framed("GPRMC,093310.80,Q,2810.7292,N,11256.4415,E,10.0,90.0,150124,,,D")).fault.error, ParseError::OutOfRange);
  EXPECT_EQ(parse_rmc(framed("GPRMC,093310.80,A,2810.7292,N,11256.4415,E,10.0,361.0,150124,,,D")).fault.field, 8);
}

TEST(NmeaVtgHdtGstZda, Parse) {
  const auto vtg = parse_vtg(framed("GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,A"));
  ASSERT_TRUE(vtg);
  EXPECT_NEAR(vtg->course_rad, 54.7 * kDeg, 1e-15);
  EXPECT_NEAR(vtg->speed_mps, 5.5 * 1852.0 / 3600.0, 1e-12);
  EXPECT_EQ(vtg->mode, 'A');
  EXPECT_EQ(parse_vtg(framed("GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,A,X")).fault.error, ParseError::FieldCount);

  const auto hdt = parse_hdt(framed("GPHDT,274.07,T"));
  ASSERT_TRUE(hdt);
  EXPECT_NEAR(hdt->heading_rad, 274.07 * kDeg, 1e-15);
  EXPECT_EQ(parse_hdt(framed("GPHDT,,T")).fault.error, ParseError::MissingField);
  EXPECT_EQ(parse_hdt(framed("GPHDT,-1.0,T")).fault.error, ParseError::OutOfRange);
  EXPECT_DOUBLE_EQ(parse_hdt(framed("HEHDT,360.0,T"))->heading_rad, 0.0);

  const auto gst = parse_gst(framed("GPGST,172814.0,0.006,0.023,0.020,273.6,0.023,0.020,0.031"));
  ASSERT_TRUE(gst);
  EXPECT_DOUBLE_EQ(gst->lat_sigma_m, 0.023);
  EXPECT_DOUBLE_EQ(gst->alt_sigma_m, 0.031);
  EXPECT_EQ(parse_gst(framed("GPGST,172814.0,0.006,0.023,0.020,273.6,-0.023,0.020,0.031")).fault.field, 6);

  const auto zda = parse_zda(framed("GPZDA,201530.00,04,07,2002,00,00"));
  ASSERT_TRUE(zda);
  EXPECT_EQ(zda->date, (UtcDate{2002, 7, 4}));
  EXPECT_EQ(zda->utc_ns_of_day, tod(20, 15, 30));
  EXPECT_EQ(parse_zda(framed("GPZDA,201530.00,31,02,2002,00,00")).fault.error, ParseError::OutOfRange);
}

TEST(Gpfpd, ParsesTheSampleLine) {
  const auto r = parse_gpfpd(kGpfpd);
  ASSERT_TRUE(r) << to_string(r.fault.error);
  const core::NavEpoch& e = r.value->epoch;
  EXPECT_EQ(e.t, (2168LL * 604800 + 370484) * kS);
  EXPECT_NEAR(e.heading_rad / kDeg, 353.425, 1e-12);
  EXPECT_NEAR(e.pitch_rad / kDeg, 0.452, 1e-12);
  EXPECT_NEAR(e.roll_rad / kDeg, 0.079, 1e-12);
  EXPECT_NEAR(e.lat_rad / kDeg, 28.17868576, 1e-12);
  EXPECT_NEAR(e.lon_rad / kDeg, 112.94064199, 1e-12);
  EXPECT_DOUBLE_EQ(e.height_m, 36.06);
  EXPECT_DOUBLE_EQ(e.v_enu_mps.x(), 0.018);
  EXPECT_DOUBLE_EQ(e.v_enu_mps.y(), -0.023);
  EXPECT_DOUBLE_EQ(e.v_enu_mps.z(), -0.041);
  EXPECT_DOUBLE_EQ(r.value->baseline_m, 0.974);
  EXPECT_EQ(r.value->nsv1, 11);
  EXPECT_EQ(r.value->nsv2, 10);
  EXPECT_EQ(e.satellites, 11);
  EXPECT_EQ(r.value->status, 0x04);
  EXPECT_EQ(e.solution, core::NavSolution::Single);
  EXPECT_TRUE(e.has_position() && e.has_velocity() && e.has_attitude());
}

TEST(Gpfpd, FormatReproducesTheSampleLine) {
  const auto r = parse_gpfpd(kGpfpd);
  ASSERT_TRUE(r);
  EXPECT_EQ(format_gpfpd(r.value->epoch, r.value->status, r.value->baseline_m, r.value->nsv2), kGpfpd + "\r\n");
}

TEST(Gpfpd, StatusNibbleMapsToSolution) {
  const auto with_status = [](const char* st) {
    return parse_gpfpd(framed(std::string("GPFPD,2168,370484.000,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,") + st));
  };
  EXPECT_EQ(with_status("05")->epoch.solution, core::NavSolution::RtkFixed);
  EXPECT_EQ(with_status("0B")->epoch.solution, core::NavSolution::RtkFixed);
  EXPECT_EQ(with_status("02")->epoch.solution, core::NavSolution::InertialOnly);
  EXPECT_EQ(with_status("00")->epoch.solution, core::NavSolution::None);
  EXPECT_EQ(with_status("13")->epoch.solution, core::NavSolution::Single);  // high nibble: satellite system only
  EXPECT_EQ(with_status("2b")->epoch.solution, core::NavSolution::RtkFixed);
  EXPECT_EQ(with_status("0G").fault.error, ParseError::BadNumber);
  EXPECT_EQ(with_status("104").fault.error, ParseError::BadNumber);
  // A terminal with its own table.
  GpfpdStatusMap custom = GpfpdStatusMap::defaults();
  custom.by_low_nibble[0x4] = core::NavSolution::Dgnss;
  EXPECT_EQ(parse_gpfpd(kGpfpd, custom)->epoch.solution, core::NavSolution::Dgnss);
}

TEST(Gpfpd, Rejections) {
  struct Case {
    std::string body;
    ParseError error;
    int field;
  };
  const std::string tail = ",353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04";
  const std::vector<Case> cases = {
      {"GPFPD,2168,604800.000" + tail, ParseError::OutOfRange, 2},
      {"GPFPD,2168,-1.0" + tail, ParseError::OutOfRange, 2},
      {"GPFPD,-1,370484.000" + tail, ParseError::OutOfRange, 1},
      {"GPFPD,21x8,370484.000" + tail, ParseError::BadNumber, 1},
      {"GPFPD,,370484.000" + tail, ParseError::MissingField, 1},
      {"GPFPD,2168,370484.000,353.425,0.452,0.079,98.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04", ParseError::OutOfRange, 6},
      {"GPFPD,2168,370484.000,353.425,95.0,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04", ParseError::OutOfRange, 4},
      {"GPFPD,2168,370484.000,nan,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04", ParseError::BadNumber, 3},
      {"GPFPD,2168,370484.000,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-inf,0.974,11,10,04", ParseError::BadNumber, 11},
      {"GPFPD,2168,370484.000,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10", ParseError::FieldCount, 0},
      {"GPFPD,2168,370484.000,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04,1", ParseError::FieldCount, 0},
      {"GPFPD,2168,370484.000" + tail.substr(0, tail.size() - 3) + ",", ParseError::MissingField, 15},
  };
  for (const auto& c : cases) {
    const auto r = parse_gpfpd(framed(c.body));
    EXPECT_FALSE(r) << c.body;
    EXPECT_EQ(r.fault.error, c.error) << c.body << ": got " << to_string(r.fault.error);
    EXPECT_EQ(r.fault.field, c.field) << c.body;
  }
  EXPECT_EQ(parse_gpfpd(kGpfpd.substr(0, 60)).fault.error, ParseError::NoChecksum);
  EXPECT_EQ(parse_gpfpd(framed("GPGGA,1")).fault.error, ParseError::WrongSentence);
}

TEST(Gpfpd, EmptyFieldsBeforeTheFirstFixAreNaN) {
  const auto r = parse_gpfpd(framed("GPFPD,0,13798.300,,,,,,,,,,,0,0,00"));
  ASSERT_TRUE(r) << to_string(r.fault.error) << " " << r.fault.field;
  EXPECT_EQ(r.value->epoch.t, 13'798'300'000'000LL);  // week 0: time not yet known
  EXPECT_FALSE(r.value->epoch.has_position());
  EXPECT_EQ(r.value->epoch.solution, core::NavSolution::None);
}

// ------------------------------------------------------------------ assembly

namespace {
struct Feed {
  NmeaEpochAssembler a;
  std::vector<core::NavEpoch> out;
  explicit Feed(NmeaEpochOptions o = {}) : a(o) {}
  void line(const std::string& body) {
    const std::string l = framed(body);
    switch (nmea_sentence_type(body)) {
      case NmeaSentence::Gga: a.add(*parse_gga(l).value, out); break;
      case NmeaSentence::Rmc: a.add(*parse_rmc(l).value, out); break;
      case NmeaSentence::Vtg: a.add(*parse_vtg(l).value); break;
      case NmeaSentence::Hdt: a.add(*parse_hdt(l).value); break;
      case NmeaSentence::Zda: a.add(*parse_zda(l).value, out); break;
      case NmeaSentence::Gst: a.add(*parse_gst(l).value, out); break;
      default: FAIL() << body;
    }
  }
};
}  // namespace

TEST(NmeaEpochAssembler, MergesGgaRmcHdtOfOneEpoch) {
  Feed f;
  f.line("GPGGA,093310.80,2810.7292,N,11256.4415,E,4,13,0.7,61.31,M,-16.80,M,1.0,0001");
  f.line("GPRMC,093310.80,A,2810.7292,N,11256.4415,E,1.944,90.0,150124,,,R");
  f.line("GPHDT,91.5,T");
  f.line("GPGGA,093310.90,2810.7293,N,11256.4416,E,4,13,0.7,61.32,M,-16.80,M,1.0,0001");
  f.a.finish(f.out);
  ASSERT_EQ(f.out.size(), 2u);
  const core::NavEpoch& e = f.out[0];
  EXPECT_EQ(e.t, *gps_time_from_utc({2024, 1, 15}, tod(9, 33, 10.8)));
  EXPECT_EQ(e.t % kS, 800'000'000);
  EXPECT_NEAR(e.height_m, 61.31 - 16.80, 1e-12);  // ellipsoidal = MSL + separation
  EXPECT_EQ(e.solution, core::NavSolution::RtkFixed);
  EXPECT_EQ(e.satellites, 13);
  EXPECT_NEAR(e.heading_rad, 91.5 * kDeg, 1e-15);
  EXPECT_NEAR(e.v_enu_mps.x(), 1.944 * 1852.0 / 3600.0, 1e-12);
  EXPECT_NEAR(e.v_enu_mps.y(), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(e.v_enu_mps.z()));  // NMEA has no vertical velocity
  // The second epoch (GGA only) takes the date of the first.
  EXPECT_EQ(f.out[1].t - e.t, 100'000'000);
  EXPECT_TRUE(std::isnan(f.out[1].heading_rad));
}

TEST(NmeaEpochAssembler, GgaBeforeTheFirstDateIsBackDated) {
  Feed f;
  f.line("GPGGA,235959.00,2810.7292,N,11256.4415,E,1,13,0.7,61.31,M,,M,,");  // no date yet
  f.line("GPGGA,000000.00,2810.7292,N,11256.4415,E,1,13,0.7,61.31,M,,M,,");
  f.line("GPZDA,000000.00,16,01,2024,00,00");  // date of the second epoch
  f.a.finish(f.out);
  ASSERT_EQ(f.out.size(), 2u);
  EXPECT_EQ(f.out[0].t, *gps_time_from_utc({2024, 1, 15}, tod(23, 59, 59)));  // the day before
  EXPECT_EQ(f.out[1].t, *gps_time_from_utc({2024, 1, 16}, 0));
  EXPECT_EQ(f.out[1].t - f.out[0].t, kS);
  EXPECT_DOUBLE_EQ(f.out[0].height_m, 61.31);  // no separation: MSL kept
}

TEST(NmeaEpochAssembler, MidnightRolloverAdvancesTheDate) {
  Feed f;
  f.line("GPRMC,235959.50,A,2810.7292,N,11256.4415,E,0.0,,311224,,,A");
  f.line("GPGGA,000000.00,2810.7292,N,11256.4415,E,1,13,0.7,61.31,M,-16.80,M,,");
  f.line("GPGGA,000000.50,2810.7292,N,11256.4415,E,1,13,0.7,61.31,M,-16.80,M,,");
  f.a.finish(f.out);
  ASSERT_EQ(f.out.size(), 3u);
  EXPECT_EQ(f.out[1].t - f.out[0].t, 500'000'000);
  EXPECT_EQ(f.out[2].t, *gps_time_from_utc({2025, 1, 1}, 500'000'000));
  EXPECT_TRUE(f.out[0].has_velocity() == false);  // speed 0 gives ve = vn = 0, vu NaN
  EXPECT_DOUBLE_EQ(f.out[0].v_enu_mps.x(), 0.0);
}

TEST(NmeaEpochAssembler, GivenDateAndLeapSecondsAreParameters) {
  NmeaEpochOptions o;
  o.date = UtcDate{2024, 1, 15};
  o.leap_seconds = 17;
  Feed f(o);
  f.line("GPGGA,093310.80,2810.7292,N,11256.4415,E,1,13,0.7,61.31,M,-16.80,M,,");
  f.a.finish(f.out);
  ASSERT_EQ(f.out.size(), 1u);
  EXPECT_EQ(f.out[0].t, *gps_time_from_utc({2024, 1, 15}, tod(9, 33, 10.8), 17));
}

TEST(NmeaEpochAssembler, UndatedAndUntimedAreCounted) {
  Feed f;
  f.line("GPHDT,91.5,T");  // no epoch yet
  f.line("GPGGA,093310.80,2810.7292,N,11256.4415,E,1,13,0.7,61.31,M,-16.80,M,,");
  f.a.finish(f.out);
  EXPECT_TRUE(f.out.empty());
  EXPECT_EQ(f.a.undated_dropped(), 1u);
  EXPECT_EQ(f.a.untimed_dropped(), 1u);
}

TEST(NmeaEpochAssembler, SecondHdtBelongsToTheNextEpoch) {
  Feed f;
  f.line("GPRMC,093310.80,A,2810.7292,N,11256.4415,E,0.0,,150124,,,A");
  f.line("GPHDT,10.0,T");
  f.line("GPHDT,20.0,T");  // the receiver sends HDT before GGA/RMC
  f.line("GPRMC,093310.90,A,2810.7292,N,11256.4415,E,0.0,,150124,,,A");
  f.a.finish(f.out);
  ASSERT_EQ(f.out.size(), 2u);
  EXPECT_NEAR(f.out[0].heading_rad, 10.0 * kDeg, 1e-15);
  EXPECT_NEAR(f.out[1].heading_rad, 20.0 * kDeg, 1e-15);
}
