// The record reader: framing, format detection, epoch merging, rejection counts.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/formats/record_reader.hpp"

using namespace navcal;
using namespace navcal::drivers::formats;

namespace {

constexpr std::int64_t kS = 1'000'000'000;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

const std::string kGpfpd =
    "$GPFPD,2168,370484.000,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04*4E";
const std::string kGtimu = "$GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0*48";
const std::string kGga = "$GPGGA,093310.80,2810.7292,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,*49";
const std::string kInspvax =
    "#INSPVAXA,COM1,0,73.5,FINESTEERING,1695,309428.000,00000040,4e77,43562;INS_SOLUTION_GOOD,INS_PSRSP,51.11637873403,"
    "-114.03825114994,1063.6093,-16.9000,-0.0845,-0.0464,-0.0127,0.138023492,0.069459386,90.000923268,0.9428,0.6688,"
    "1.4746,0.0430,0.0518,0.0521,0.944295466,0.944567084,1.000131845,3,0*e877c178";
const std::string kSbg =
    "# Exporter with the sbgCenter application\n"
    "GPS Time (S)\tRoll\tPitch\tYaw\tLatitude\tLongitude\tAltitude MSL (m)\n"
    "910.540\t-1.773\t9.946\t154.857\t39.000000000\t116.000000000\t70.000\n"
    "910.550\t-1.728\t9.873\t154.853\t39.000000000\t116.000000000\t70.000\n";

std::string gpfpd_at(long week, double tow, const char* status = "04") {
  char body[256];
  std::snprintf(body, sizeof body,
                "GPFPD,%ld,%.3f,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,%s", week,
                tow, status);
  return nmea_frame(body);
}

std::string framed(const std::string& body) { return nmea_frame(body); }

}  // namespace

TEST(RecordFormat, NamesRoundTrip) {
  for (const char* n : {"auto", "gpfpd", "inspvax", "sbg", "nmea", "csv"}) {
    const auto f = parse_format(n);
    ASSERT_TRUE(f) << n;
    EXPECT_EQ(to_string(*f), n);
  }
  EXPECT_FALSE(parse_format("GPFPD"));
  EXPECT_FALSE(parse_format(""));
}

TEST(RecordFormat, DetectsEachFormatFromItsFirstLines) {
  EXPECT_EQ(detect_format(kGpfpd + "\r\n"), Format::Gpfpd);
  EXPECT_EQ(detect_format(kGtimu + "\r\n"), Format::Gpfpd);
  EXPECT_EQ(detect_format("\x01\x02garbage" + kGga + "\r\n"), Format::Nmea);
  EXPECT_EQ(detect_format(kGga + "\r\n" + kGpfpd + "\r\n"), Format::Gpfpd);  // $GPFPD wins
  EXPECT_EQ(detect_format(kInspvax + "\r\n"), Format::Inspvax);
  EXPECT_EQ(detect_format(kSbg), Format::Sbg);
  EXPECT_EQ(detect_format(std::string(kNavCsvHeader) + "\n2168,1.0,,,,,,,,,\n"), Format::Csv);
  EXPECT_EQ(detect_format(std::string(kImuCsvHeader) + "\n"), Format::Csv);
  EXPECT_FALSE(detect_format("hello\nworld\n"));
  EXPECT_FALSE(detect_format(""));
}

TEST(RecordReader, GpfpdWithGarbageAndBrokenLines) {
  std::string data;
  data += "\x01\xff boot banner\r\n";                        // line 1: garbage before the first '$'
  data += gpfpd_at(2168, 370484.0);                           // line 2
  data += kGtimu + "\r\n";                                    // line 3
  data += kGpfpd.substr(0, kGpfpd.size() - 1) + "F\r\n";      // line 4: bad checksum
  data += kGpfpd.substr(0, 50) + "\r\n";                      // line 5: truncated
  data += framed("GPFPD,2168,370484.100,353.425,0.452,0.079,98.0,112.9,36.06,0.018,-0.023,-0.041,0.974,11,10,04");  // 6: lat 98°
  data += "$GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00*74\r\n";  // 7: other sentence
  data += "$GPFPD," + std::string(5000, '1') + "\r\n";         // line 8: overlong
  data += "xx" + gpfpd_at(2168, 370484.2);                     // line 9: garbage prefix
  data += gpfpd_at(2168, 370484.3).substr(0, 30) + gpfpd_at(2168, 370484.4);  // 10: cut short, then a good one
  std::string no_final_newline = gpfpd_at(2168, 370484.5);
  no_final_newline.resize(no_final_newline.size() - 2);
  data += no_final_newline;                                    // line 11, unterminated

  const ParsedRecord r = read_record(data);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.format, Format::Gpfpd);
  ASSERT_EQ(r.nav.size(), 4u);
  EXPECT_EQ(r.nav[0].t, (2168LL * 604800 + 370484) * kS);
  EXPECT_EQ(r.nav[1].t - r.nav[0].t, 200'000'000);
  EXPECT_EQ(r.nav[2].t - r.nav[0].t, 400'000'000);
  EXPECT_EQ(r.nav[3].t - r.nav[0].t, 500'000'000);
  ASSERT_EQ(r.imu.size(), 1u);
  EXPECT_EQ(r.stats.rejected_for(ParseError::BadChecksum), 1u);
  EXPECT_EQ(r.stats.rejected_for(ParseError::NoChecksum), 1u);
  EXPECT_EQ(r.stats.rejected_for(ParseError::OutOfRange), 1u);
  EXPECT_EQ(r.stats.rejected_for(ParseError::Overlong), 1u);
  EXPECT_EQ(r.stats.rejected_for(ParseError::Cut), 1u);  // line 10's first sentence
  EXPECT_EQ(r.stats.rejected_total(), 5u);
  EXPECT_EQ(r.stats.ignored, 1u);
  EXPECT_EQ(r.stats.accepted, 5u);
  EXPECT_GT(r.stats.skipped_bytes, 0u);
  // Diagnostics name the line and field.
  ASSERT_GE(r.diagnostics.size(), 3u);
  EXPECT_EQ(r.diagnostics[0].line, 4u);
  EXPECT_EQ(r.diagnostics[0].error, ParseError::BadChecksum);
  EXPECT_EQ(r.diagnostics[1].line, 5u);
  EXPECT_EQ(r.diagnostics[2].line, 6u);
  EXPECT_EQ(r.diagnostics[2].field, 6);
  EXPECT_EQ(r.diagnostics[2].text(), "line 6, field 6 (latitude): field value out of range");
  EXPECT_NE(r.summary().find("checksum mismatch: 1"), std::string::npos) << r.summary();
}

// Guards the count of lines damaged by binary bytes (a noisy serial link): each
// damaged line of a known sentence is rejected once, with its reason, never
// "ignored" — whether the bytes hold a '#' (the framer cuts the line there and
// its tail looks like a NovAtel log), a '$', a line feed, or none of these.
// Before, the '#' case counted as ignored and three damaged lines as two.
TEST(RecordReader, LinesDamagedByBinaryBytesAreRejectedOnceEach) {
  const auto damage = [](std::string line, std::size_t at, std::string_view bytes) {
    return line.replace(at, bytes.size(), bytes);
  };
  std::string data;
  for (int k = 0; k < 10; ++k) {
    std::string line = gpfpd_at(2168, 370484.0 + k);
    if (k == 2) line = damage(line, 25, std::string_view("\xff#\x11", 3));   // '#' among the bytes
    if (k == 4) line = damage(line, 30, std::string_view("\x01$\x87\x00", 4));  // '$' among them
    if (k == 6) line = damage(line, 40, std::string_view("\x0a\x9c", 2));    // a line feed among them
    if (k == 8) line = damage(line, 20, std::string_view("\xff\xfe\x80", 3));  // high bytes only
    data += line;
  }
  const ParsedRecord r = read_record(data, Format::Gpfpd);
  EXPECT_EQ(r.nav.size(), 6u);
  EXPECT_EQ(r.stats.rejected_total(), 4u) << r.summary();
  EXPECT_EQ(r.stats.ignored, 0u) << r.summary();
  EXPECT_EQ(r.stats.rejected_for(ParseError::Cut), 2u);
  EXPECT_EQ(r.stats.rejected_for(ParseError::NoChecksum), 1u);
  EXPECT_EQ(r.stats.rejected_for(ParseError::Binary), 1u);
  ASSERT_EQ(r.diagnostics.size(), 4u);
  EXPECT_EQ(r.diagnostics[0].line, 3u);
  EXPECT_EQ(r.diagnostics[0].text(), "line 3: damaged line: cut short by a '$' or '#' among its bytes");
  EXPECT_EQ(r.diagnostics[1].line, 5u);
  EXPECT_EQ(r.diagnostics[2].line, 7u);
  EXPECT_EQ(r.diagnostics[3].line, 10u);  // the line feed made line 7 two physical lines
  EXPECT_EQ(r.diagnostics[3].error, ParseError::Binary);

  // The same in a NovAtel log, with a '$' among the bytes, and one good log
  // whose terminator was lost before the next (the cut one is the damaged one).
  std::string nov = kInspvax + "\r\n" + damage(kInspvax, 60, std::string_view("\x80$\x05", 3)) + "\r\n" +
                    kInspvax.substr(0, 70) + kInspvax + "\r\n";
  const ParsedRecord n = read_record(nov, Format::Inspvax);
  EXPECT_EQ(n.stats.rejected_total(), 2u) << n.summary();
  EXPECT_EQ(n.stats.rejected_for(ParseError::Cut), 2u);
  EXPECT_EQ(n.stats.ignored, 0u);
  EXPECT_EQ(n.stats.accepted, 2u);
}

TEST(RecordReader, TerminatorsCrLfCrlfAndLineNumbers) {
  const std::string a = gpfpd_at(2168, 1.0), b = gpfpd_at(2168, 2.0);
  const auto body = [](const std::string& s) { return s.substr(0, s.size() - 2); };
  for (const std::string& sep : {std::string("\n"), std::string("\r"), std::string("\r\n")}) {
    const std::string data = body(a) + sep + "$GPFPD,bad*00" + sep + body(b) + sep;
    const ParsedRecord r = read_record(data, Format::Gpfpd);
    ASSERT_EQ(r.nav.size(), 2u) << "separator size " << sep.size();
    ASSERT_EQ(r.diagnostics.size(), 1u);
    EXPECT_EQ(r.diagnostics[0].line, 2u);
    EXPECT_EQ(r.stats.skipped_bytes, 0u);
  }
}

TEST(RecordReader, ChunkingDoesNotChangeTheResult) {
  std::string data = "junk" + gpfpd_at(2168, 10.0) + kGtimu + "\r\n" + gpfpd_at(2168, 10.1) + "\r\n\r\n" + gpfpd_at(2168, 10.2);
  const ParsedRecord whole = read_record(data);
  for (std::size_t chunk : {1u, 2u, 7u, 64u}) {
    ReadOptions o;
    o.detect_bytes = 16;  // detection from a partial head, then replay
    RecordReader reader(Format::Auto, o);
    for (std::size_t i = 0; i < data.size(); i += chunk) reader.push(std::string_view(data).substr(i, chunk));
    const ParsedRecord r = reader.finish();
    EXPECT_EQ(r.format, Format::Gpfpd);
    ASSERT_EQ(r.nav.size(), whole.nav.size()) << chunk;
    EXPECT_EQ(r.imu.size(), whole.imu.size());
    EXPECT_EQ(r.stats.skipped_bytes, whole.stats.skipped_bytes);
    for (std::size_t i = 0; i < r.nav.size(); ++i) EXPECT_EQ(r.nav[i].t, whole.nav[i].t);
  }
  std::istringstream is(data);
  EXPECT_EQ(read_record(is).nav.size(), whole.nav.size());
}

// Guards the week boundary: TOW 604799.9 of week 2168 is followed 0.1 s later
// by TOW 0.0 of week 2169; time tags stay monotonic and 100 ms apart.
TEST(RecordReader, WeekRolloverKeepsTimeMonotonic) {
  const std::string data = gpfpd_at(2168, 604799.9) + gpfpd_at(2169, 0.0) + gpfpd_at(2169, 0.1);
  const ParsedRecord r = read_record(data);
  ASSERT_EQ(r.nav.size(), 3u);
  EXPECT_EQ(r.nav[1].t - r.nav[0].t, 100'000'000);
  EXPECT_EQ(r.nav[2].t - r.nav[1].t, 100'000'000);
  // A terminal sending 10-bit weeks (2168 mod 1024 = 120), resolved near a reference.
  ReadOptions o;
  o.reference_week = 2160;
  const ParsedRecord t = read_record(gpfpd_at(120, 370484.0), Format::Gpfpd, o);
  ASSERT_EQ(t.nav.size(), 1u);
  EXPECT_EQ(t.nav[0].t, (2168LL * 604800 + 370484) * kS);
}

TEST(RecordReader, NmeaSentencesOfOneEpochBecomeOneEpoch) {
  std::string data;
  data += framed("GNZDA,093310.00,15,01,2024,00,00");
  data += kGga + "\r\n";
  data += framed("GNRMC,093310.80,A,2810.7292,N,11256.4415,E,1.944,45.0,150124,,,A");
  data += framed("GNVTG,45.0,T,,M,1.944,N,3.6,K,A");
  data += framed("GPHDT,44.5,T");
  data += framed("GNGST,093310.80,0.006,0.023,0.020,273.6,0.023,0.020,0.031");
  data += framed("GPGGA,093310.90,2810.7293,N,11256.4416,E,1,13,52.7,61.31,M,-16.80,M,,");
  data += framed("GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1");
  const ParsedRecord r = read_record(data);
  ASSERT_TRUE(r.ok()) << r.summary();
  EXPECT_EQ(r.format, Format::Nmea);
  ASSERT_EQ(r.nav.size(), 2u) << r.summary();
  const core::NavEpoch& e = r.nav[0];
  const auto expected_t = gps_time_from_utc({2024, 1, 15}, (9 * 3600 + 33 * 60 + 10) * kS + 800'000'000);
  EXPECT_EQ(e.t, *expected_t);
  EXPECT_NEAR(e.lat_rad / kDeg, 28.0 + 10.7292 / 60.0, 1e-12);
  EXPECT_NEAR(e.height_m, 61.31 - 16.80, 1e-12);
  EXPECT_NEAR(e.heading_rad / kDeg, 44.5, 1e-12);
  const double v = 1.944 * 1852.0 / 3600.0;
  EXPECT_NEAR(e.v_enu_mps.x(), v * std::sin(45.0 * kDeg), 1e-12);
  EXPECT_NEAR(e.v_enu_mps.y(), v * std::cos(45.0 * kDeg), 1e-12);
  EXPECT_EQ(e.solution, core::NavSolution::Single);
  EXPECT_EQ(r.stats.accepted, 7u);
  EXPECT_EQ(r.stats.ignored, 1u);  // GSA
}

TEST(RecordReader, NmeaWithoutADateNeedsOne) {
  const std::string data = kGga + "\r\n";
  const ParsedRecord r = read_record(data, Format::Nmea);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(r.nav.empty());
  EXPECT_EQ(r.stats.rejected_for(ParseError::NoDate), 1u);
  ReadOptions o;
  o.utc_date = UtcDate{2024, 1, 15};
  const ParsedRecord d = read_record(data, Format::Nmea, o);
  ASSERT_TRUE(d.ok()) << d.error;
  ASSERT_EQ(d.nav.size(), 1u);
}

TEST(RecordReader, NovatelEpochsOfOneTimeAreMerged) {
  const std::string inspva = novatel_frame(
      "INSPVAA,COM1,0,73.5,FINESTEERING,1695,309428.000,00000040,4e77,43562;1695,309428.000,51.116381983,"
      "-114.038188226,1046.870220,0.000681,-0.001069,-0.002040,1.523867,-0.390749,91.045234,INS_SOLUTION_GOOD");
  const ParsedRecord r = read_record(inspva + kInspvax + "\r\n" + "#BESTPOSA,COM1;1*00000000\r\n");
  EXPECT_EQ(r.format, Format::Inspvax);
  ASSERT_EQ(r.nav.size(), 1u) << r.summary();
  EXPECT_DOUBLE_EQ(r.nav[0].height_m, 1046.870220);  // the first record's value is kept
  EXPECT_EQ(r.nav[0].solution, core::NavSolution::Single);  // INSPVA left it unknown; INSPVAX fills it
  EXPECT_EQ(r.stats.rejected_for(ParseError::BadChecksum), 1u);
}

TEST(RecordReader, SbgAndCsv) {
  ReadOptions o;
  o.sbg_gps_week = 2300;
  const ParsedRecord s = read_record(kSbg, Format::Auto, o);
  ASSERT_TRUE(s.ok()) << s.error;
  EXPECT_EQ(s.format, Format::Sbg);
  ASSERT_EQ(s.nav.size(), 2u);
  EXPECT_EQ(s.nav[0].t, 2300LL * 604800 * kS + 910'540'000'000LL);
  EXPECT_EQ(s.stats.ignored, 2u);  // comment + header

  const ParsedRecord bad = read_record("# x\nTime Roll Pitch\n1 2 3\n", Format::Sbg);
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.error.find("GPS Time (S)"), std::string::npos);

  const std::string csv = std::string(kImuCsvHeader) + "\r\n2168,1.000,0.1,0.2,0.3,0,0,9.8\r\n2168,1.005,0.1,x,0.3,0,0,9.8\r\n";
  const ParsedRecord c = read_record(csv);
  EXPECT_EQ(c.format, Format::Csv);
  ASSERT_EQ(c.imu.size(), 1u);
  EXPECT_NEAR(c.imu[0].gyro_radps.y(), 0.2 * kDeg, 1e-15);
  ASSERT_EQ(c.diagnostics.size(), 1u);
  EXPECT_EQ(c.diagnostics[0].line, 3u);
  EXPECT_EQ(c.diagnostics[0].text(), "line 3, field 4 (gyro_y_dps): field is not a finite number");
}

// What `navcal convert --from auto --to csv` does: read, write CSV, read back.
TEST(RecordReader, ConvertGpfpdToCsvAndBack) {
  std::string data;
  for (int i = 0; i < 20; ++i) data += gpfpd_at(2168, 370484.0 + 0.05 * i, i < 10 ? "05" : "02");
  const ParsedRecord r = read_record(data);
  ASSERT_EQ(r.nav.size(), 20u);
  std::ostringstream os;
  write_nav_csv(os, r.nav);
  const ParsedRecord back = read_record(os.str());
  EXPECT_EQ(back.format, Format::Csv);
  ASSERT_EQ(back.nav.size(), r.nav.size());
  for (std::size_t i = 0; i < r.nav.size(); ++i) {
    EXPECT_EQ(back.nav[i].t, r.nav[i].t);
    EXPECT_NEAR(back.nav[i].lat_rad, r.nav[i].lat_rad, 1e-11);
    EXPECT_NEAR(back.nav[i].heading_rad, r.nav[i].heading_rad, 1e-8);
    EXPECT_NEAR(back.nav[i].v_enu_mps.z(), r.nav[i].v_enu_mps.z(), 1e-4);
  }
}

TEST(RecordReader, UndetectableInputIsAnError) {
  const ParsedRecord r = read_record("hello\nworld\n");
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.format, Format::Auto);
  EXPECT_NE(r.summary().find("cannot detect"), std::string::npos);
  const ParsedRecord e = read_record(std::string_view{});
  EXPECT_FALSE(e.ok());
}

// The parsers are fuzz entry points: arbitrary bytes and mutated good lines
// must never crash or produce records outside the valid ranges.
TEST(RecordReader, ArbitraryBytesAreSafe) {
  std::mt19937 rng(12345);
  const std::vector<std::string> seeds = {gpfpd_at(2168, 1.0), kGtimu + "\r\n", kGga + "\r\n", kInspvax + "\r\n", kSbg,
                                          std::string(kNavCsvHeader) + "\n2168,1.0,28,112,36,0,0,0,10,1,2\n"};
  for (int iter = 0; iter < 3000; ++iter) {
    std::string s = seeds[static_cast<std::size_t>(iter) % seeds.size()];
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < edits && !s.empty(); ++k) {
      const std::size_t at = rng() % s.size();
      switch (rng() % 3) {
        case 0: s[at] = static_cast<char>(rng() & 0xFF); break;
        case 1: s.erase(at, 1 + rng() % 8); break;
        default: s.insert(at, 1, static_cast<char>(rng() & 0xFF)); break;
      }
    }
    for (Format f : {Format::Auto, Format::Gpfpd, Format::Nmea, Format::Inspvax, Format::Sbg, Format::Csv}) {
      ReadOptions o;
      o.utc_date = UtcDate{2024, 1, 15};
      const ParsedRecord r = read_record(s, f, o);
      for (const auto& e : r.nav) {
        EXPECT_TRUE(!(std::fabs(e.lat_rad) > core::kPi / 2)) << s;
        EXPECT_TRUE(!(e.heading_rad < 0 || e.heading_rad >= 2 * core::kPi)) << s;
        EXPECT_GE(e.t, 0);
      }
    }
  }
}
