#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/nmea.hpp"

using namespace navcal;
using namespace navcal::drivers::formats;

namespace {

// Golden vectors: real terminal output with verified checksums (shared/data/sample-lines.md).
const char* const kSamples[] = {
    "$GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0*48",
    "$GTIMU,2411,288621.420,-0.2133,-0.0368,-0.0950,-0.0056,0.0147,0.9988,44.5*6F",
    "$GTIMU,0,13798.300,-0.1267,0.2201,-0.0631,0.3407,0.1559,0.9255,49.8*68",
};

std::vector<std::string> frame_all(LineFramer& f, const std::vector<std::string>& chunks) {
  std::vector<std::string> lines;
  for (const auto& c : chunks) f.push(c, [&](std::string_view l) { lines.emplace_back(l); });
  return lines;
}

}  // namespace

TEST(NmeaChecksum, SampleLinesVerify) {
  for (const char* line : kSamples) {
    const Checked c = check_nmea(line);
    EXPECT_EQ(c.error, ParseError::None) << line;
    EXPECT_EQ(nmea_frame(c.body), std::string(line) + "\r\n");
  }
  EXPECT_EQ(nmea_checksum("GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), 0x48);
  // The $GPFPD and $GPGGA sample lines: same XOR over other sentences.
  EXPECT_EQ(check_nmea("$GPFPD,2168,370484.000,353.425,0.452,0.079,28.17868576,112.94064199,36.06,0.018,-0.023,-0.041,0.974,11,10,04*4E").error,
            ParseError::None);
  EXPECT_EQ(check_nmea("$GPGGA,093310.80,2810.7292,N,11256.4415,E,1,13,52.7,61.31,M,-16.80,M,,*49").error, ParseError::None);
}

TEST(NmeaChecksum, LowerCaseHexAcceptedAndTerminatorTolerated) {
  EXPECT_EQ(check_nmea("$GTIMU,2411,288621.420,-0.2133,-0.0368,-0.0950,-0.0056,0.0147,0.9988,44.5*6f").error, ParseError::None);
  EXPECT_EQ(check_nmea(std::string(kSamples[0]) + "\r\n").error, ParseError::None);
}

TEST(Gtimu, ParsesSampleLinesToSi) {
  const auto r = parse_gtimu(kSamples[0]);
  ASSERT_EQ(r.error, ParseError::None);
  ASSERT_TRUE(r.sample);
  const auto& s = *r.sample;
  EXPECT_EQ(s.device_time_ns, (2168LL * 604800 + 370484) * 1'000'000'000LL);
  EXPECT_DOUBLE_EQ(s.gyro_radps.x(), core::deg_to_rad(-0.0993));
  EXPECT_DOUBLE_EQ(s.gyro_radps.y(), core::deg_to_rad(0.2741));
  EXPECT_DOUBLE_EQ(s.gyro_radps.z(), core::deg_to_rad(-0.0604));
  EXPECT_DOUBLE_EQ(s.accel_mps2.x(), -0.0012 * 9.80665);
  EXPECT_DOUBLE_EQ(s.accel_mps2.z(), 0.9957 * 9.80665);
  EXPECT_DOUBLE_EQ(s.temperature_c, 41.0);

  const auto r2 = parse_gtimu(kSamples[1]);
  ASSERT_TRUE(r2.sample);
  EXPECT_EQ(r2.sample->device_time_ns, 2411LL * 604800 * 1'000'000'000LL + 288'621'420'000'000LL);

  // Week 0: time not yet known, the TOW is kept as seconds since week 0.
  const auto r3 = parse_gtimu(kSamples[2]);
  ASSERT_TRUE(r3.sample);
  EXPECT_EQ(r3.sample->device_time_ns, 13'798'300'000'000LL);
}

TEST(Gtimu, FormatReproducesSampleLines) {
  for (const char* line : kSamples) {
    const auto r = parse_gtimu(line);
    ASSERT_TRUE(r.sample) << line;
    EXPECT_EQ(format_gtimu(*r.sample), std::string(line) + "\r\n");
  }
}

TEST(Gtimu, RoundTripOfGeneratedSamples) {
  core::ImuSample s;
  s.device_time_ns = (2300LL * 604800 + 604799) * 1'000'000'000LL + 999'000'000;  // last ms of a week
  s.gyro_radps = {core::deg_to_rad(123.4567), core::deg_to_rad(-0.0001), 0.0};
  s.accel_mps2 = {-1.5 * 9.80665, 0.0, 9.80665};
  s.temperature_c = -12.3;
  const std::string line = format_gtimu(s);
  EXPECT_EQ(line, nmea_frame("GTIMU,2300,604799.999,123.4567,-0.0001,0.0000,-1.5000,0.0000,1.0000,-12.3"));
  const auto r = parse_gtimu(line);
  ASSERT_TRUE(r.sample);
  EXPECT_EQ(r.sample->device_time_ns, s.device_time_ns);
  EXPECT_NEAR(r.sample->gyro_radps.x(), s.gyro_radps.x(), 1e-15);
  EXPECT_EQ(format_gtimu(*r.sample), line);
}

// Guards the week carry: a time tag 0.04 ms before a week boundary rounds to
// the boundary and must print as the next week's TOW 0, never "604800.000".
TEST(Gtimu, FormatCarriesIntoNextWeek) {
  core::ImuSample s;
  s.device_time_ns = 2300LL * 604800 * 1'000'000'000LL - 40'000;
  s.temperature_c = 20.0;
  const std::string line = format_gtimu(s);
  EXPECT_EQ(line.rfind("$GTIMU,2300,0.000,", 0), 0u) << line;
}

// Guards 2 kHz output: a tag between whole milliseconds gets a fourth TOW
// decimal (0.1 ms), so consecutive samples 500 µs apart keep distinct tags and
// parse back exactly; whole milliseconds keep the terminal's three decimals.
TEST(Gtimu, HalfMillisecondTagsKeepAFourthDecimal) {
  core::ImuSample s;
  s.temperature_c = 20.0;
  const core::GpsTimeNs t0 = (2300LL * 604800 + 1000) * 1'000'000'000LL;
  std::string previous;
  for (int k = 0; k < 4; ++k) {
    s.device_time_ns = t0 + k * 500'000;
    const std::string line = format_gtimu(s);
    EXPECT_EQ(line.rfind(k % 2 ? "$GTIMU,2300,1000.00" + std::to_string(k / 2) + "5," : "$GTIMU,2300,1000.00" + std::to_string(k / 2) + ",", 0), 0u) << line;
    const auto r = parse_gtimu(line);
    ASSERT_TRUE(r.sample) << line;
    EXPECT_EQ(r.sample->device_time_ns, s.device_time_ns) << line;
    EXPECT_NE(line, previous);
    previous = line;
  }
}

TEST(Gtimu, ValuesThatRoundToZeroCarryNoSign) {
  core::ImuSample s;
  s.device_time_ns = 1'000'000'000;
  s.gyro_radps = {core::deg_to_rad(-0.00001), 0, 0};
  EXPECT_EQ(format_gtimu(s).find("-0.0000"), std::string::npos);
}

TEST(Gtimu, EmptyTemperatureIsNaNAndRoundTrips) {
  const std::string line = nmea_frame("GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,");
  const auto r = parse_gtimu(line);
  ASSERT_TRUE(r.sample);
  EXPECT_TRUE(std::isnan(r.sample->temperature_c));
  EXPECT_EQ(format_gtimu(*r.sample), line);
}

TEST(Gtimu, Rejections) {
  struct Case {
    std::string line;
    ParseError expected;
    const char* why;
  };
  const std::string good_body = "GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0";
  const std::vector<Case> cases = {
      {"$GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0*49", ParseError::BadChecksum, "checksum off by one"},
      {"$GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.1*48", ParseError::BadChecksum, "data changed"},
      {"$" + good_body, ParseError::NoChecksum, "missing '*'"},
      {"$" + good_body + "*4", ParseError::NoChecksum, "one hex digit"},
      {"$" + good_body + "*4G", ParseError::NoChecksum, "not hex"},
      {"GTIMU,1*00", ParseError::NoStart, "no '$'"},
      {"", ParseError::NoStart, "empty"},
      {nmea_frame("GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957"), ParseError::FieldCount, "8 fields"},
      {nmea_frame(good_body + ",1"), ParseError::FieldCount, "10 fields"},
      {nmea_frame("GTIMU"), ParseError::FieldCount, "no fields"},
      {nmea_frame("GPIMU" + good_body.substr(5)), ParseError::WrongSentence, "other talker"},
      {nmea_frame("GTIMUX" + good_body.substr(5)), ParseError::WrongSentence, "longer type"},
      {nmea_frame("GPFPD,2168,370484.000"), ParseError::WrongSentence, "other sentence"},
      {nmea_frame("GTIMU,2168,370484.000,-0.0993,abc,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::BadNumber, "non-numeric gyro"},
      {nmea_frame("GTIMU,2168,370484.000,-0.0993,0.27x,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::BadNumber, "trailing junk"},
      {nmea_frame("GTIMU,2168,370484.000,,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::BadNumber, "empty gyro"},
      {nmea_frame("GTIMU,2168.5,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::BadNumber, "fractional week"},
      {nmea_frame("GTIMU,2168,370484.000,nan,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::BadNumber, "NaN"},
      {nmea_frame("GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,inf,0.9957,41.0"), ParseError::BadNumber, "infinity"},
      {nmea_frame("GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,1e999"), ParseError::BadNumber, "overflow"},
      {nmea_frame("GTIMU,2168,604800.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::OutOfRange, "TOW = one week"},
      {nmea_frame("GTIMU,2168,-0.001,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::OutOfRange, "negative TOW"},
      {nmea_frame("GTIMU,-1,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::OutOfRange, "negative week"},
      {nmea_frame("GTIMU,99999,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,0.9957,41.0"), ParseError::OutOfRange, "absurd week"},
      // Regression (fuzz target invariant: a sample is finite): 1e308 g is a
      // finite field but no finite m/s² value; the sample had accel = inf.
      {nmea_frame("GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-0.0012,0.0078,1e308,41.0"), ParseError::OutOfRange, "accel overflows m/s²"},
      {nmea_frame("GTIMU,2168,370484.000,-0.0993,0.2741,-0.0604,-1.7e308,0.0078,0.9957,41.0"), ParseError::OutOfRange, "accel overflows m/s²"},
  };
  for (const auto& c : cases) {
    const auto r = parse_gtimu(c.line);
    EXPECT_EQ(r.error, c.expected) << c.why << ": " << c.line << " gave " << to_string(r.error);
    EXPECT_FALSE(r.sample) << c.why;
  }
}

TEST(LineFramer, ResyncsAfterGarbage) {
  LineFramer f;
  const auto lines = frame_all(f, {std::string("\x01\xff junk,*12\r\n") + kSamples[0] + "\r\nxx" + kSamples[1] + "\n"});
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], kSamples[0]);
  EXPECT_EQ(lines[1], kSamples[1]);
  EXPECT_EQ(f.skipped_bytes(), 13u + 2u);
}

TEST(LineFramer, StartCharacterInsideALineBeginsANewLine) {
  LineFramer f;
  // A sentence cut short by a glitch, immediately followed by a good one.
  const auto lines = frame_all(f, {std::string("$GTIMU,2168,3704") + kSamples[2] + "\r\n"});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], kSamples[2]);
  EXPECT_EQ(f.skipped_bytes(), 16u);
}

TEST(LineFramer, LineSplitAcrossPushes) {
  const std::string stream = std::string(kSamples[0]) + "\r\n" + kSamples[1] + "\r\n" + kSamples[2] + "\n";
  // Every split point, including between '\r' and '\n'.
  for (std::size_t cut = 0; cut <= stream.size(); ++cut) {
    LineFramer f;
    const auto lines = frame_all(f, {stream.substr(0, cut), stream.substr(cut)});
    ASSERT_EQ(lines.size(), 3u) << "cut at " << cut;
    EXPECT_EQ(lines[0], kSamples[0]);
    EXPECT_EQ(lines[1], kSamples[1]);
    EXPECT_EQ(lines[2], kSamples[2]);
  }
  // One byte at a time.
  LineFramer f;
  std::vector<std::string> chunks;
  for (char c : stream) chunks.emplace_back(1, c);
  EXPECT_EQ(frame_all(f, chunks).size(), 3u);
  EXPECT_EQ(f.skipped_bytes(), 0u);
}

TEST(LineFramer, NovatelLinesStartWithHash) {
  LineFramer f;
  const auto lines = frame_all(f, {"#INSPVAXA,COM1,0*e877c178\r\n"});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "#INSPVAXA,COM1,0*e877c178");
}

TEST(LineFramer, OverlongLineIsCountedAndDroppedWithoutLosingTheNextLine) {
  LineFramer f(80);
  // An overlong line holding '$' characters: they must not restart a line
  // before the newline ends the dropped one.
  const std::string longline = "$GTIMU," + std::string(100, '1') + "$GTIMU,2" + std::string(50, '2');
  const auto lines = frame_all(f, {longline.substr(0, 30), longline.substr(30) + "\r\n" + kSamples[0] + "\r\n"});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], kSamples[0]);
  EXPECT_EQ(f.overlong(), 1u);
}

TEST(LineFramer, LengthCapIsExclusiveOfTheTerminator) {
  const std::string line = std::string(kSamples[0]);  // 75 characters
  {
    LineFramer f(line.size());
    EXPECT_EQ(frame_all(f, {line + "\r", "\n"}).size(), 1u);
    EXPECT_EQ(f.overlong(), 0u);
  }
  {
    LineFramer f(line.size() - 1);
    EXPECT_EQ(frame_all(f, {line + "\r\n" + line.substr(0, line.size() - 1) + "\n"}).size(), 1u);
    EXPECT_EQ(f.overlong(), 1u);
  }
}

// Terminal logs end lines with "\n", "\r\n" or a lone "\r" (old serial
// loggers); a lone CR must end the line, not glue two sentences together.
TEST(LineFramer, LoneCarriageReturnEndsALine) {
  LineFramer f;
  const auto lines = frame_all(f, {std::string(kSamples[0]) + "\r" + kSamples[1] + "\r" + kSamples[2] + "\r"});
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[2], kSamples[2]);
  EXPECT_EQ(f.skipped_bytes(), 0u);
}

TEST(LineFramer, LineNumbersCountEveryTerminatorOnce) {
  LineFramer f;
  std::vector<std::uint64_t> numbers;
  const std::string stream = std::string("garbage\r\n\n") + kSamples[0] + "\r\n" + kSamples[1] + "\r" + kSamples[2] + "\n";
  for (std::size_t cut = 0; cut <= stream.size(); ++cut) {
    LineFramer g;
    numbers.clear();
    for (const auto& part : {stream.substr(0, cut), stream.substr(cut)})
      g.push(part, [&](std::string_view) { numbers.push_back(g.line_number()); });
    ASSERT_EQ(numbers, (std::vector<std::uint64_t>{3, 4, 5})) << "cut at " << cut;
  }
}

TEST(LineFramer, AnyLineModeAndFinishFlushTheLastLine) {
  LineFramer f(512, LineFramer::Mode::AnyLine);
  std::vector<std::string> lines;
  const auto keep = [&](std::string_view l) { lines.emplace_back(l); };
  f.push("# comment\r\n\r\ngps_week,gps_tow_s\n2168,1.0$x\r2168,", keep);
  f.push("2.0", keep);
  f.finish(keep);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0], "# comment");
  EXPECT_EQ(lines[2], "2168,1.0$x");  // no start characters in this mode
  EXPECT_EQ(lines[3], "2168,2.0");
  EXPECT_EQ(f.line_number(), 5u);
}
