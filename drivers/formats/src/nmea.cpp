#include "navcal/drivers/formats/nmea.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <system_error>

#include "navcal/core/time.hpp"
#include "navcal/core/units.hpp"
#include "text_fields.hpp"

namespace navcal::drivers::formats {
namespace {

constexpr char kHex[] = "0123456789ABCDEF";

using detail::hex_value;  // lower case accepted on input; we emit upper case

// The highest GPS week accepted: 4-digit weeks reach the year 2171, and keep
// week·604800·1e9 ns far inside int64.
constexpr long kMaxGpsWeek = 9999;

using detail::parse_double;
using detail::parse_long;

// Fixed-point text with `decimals` digits; "-0.0000" is written as "0.0000" so
// that a value that rounds to zero does not carry a meaningless sign.
void append_fixed(std::string& out, double v, int decimals) {
  char buf[64];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  std::string_view s(buf, ec == std::errc() ? static_cast<std::size_t>(p - buf) : 0);
  if (!s.empty() && s.front() == '-' && s.find_first_not_of("-0.") == std::string_view::npos) s.remove_prefix(1);
  out.append(s);
}

void append_int(std::string& out, long long v) {
  char buf[24];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, ec == std::errc() ? static_cast<std::size_t>(p - buf) : 0);
}

}  // namespace

std::uint8_t nmea_checksum(std::string_view body) {
  // XOR is byte-wise: fold eight bytes at a time, then the bytes of the word.
  std::uint64_t w8 = 0;
  std::size_t i = 0;
  for (; i + 8 <= body.size(); i += 8) {
    std::uint64_t w;
    std::memcpy(&w, body.data() + i, 8);
    w8 ^= w;
  }
  w8 ^= w8 >> 32;
  w8 ^= w8 >> 16;
  w8 ^= w8 >> 8;
  auto x = static_cast<std::uint8_t>(w8 & 0xFFu);
  for (; i < body.size(); ++i) x ^= static_cast<std::uint8_t>(body[i]);
  return x;
}

std::string nmea_frame(std::string_view body) {
  const std::uint8_t cs = nmea_checksum(body);
  std::string out;
  out.reserve(body.size() + 6);
  out.push_back('$');
  out.append(body);
  out.push_back('*');
  out.push_back(kHex[cs >> 4]);
  out.push_back(kHex[cs & 0x0F]);
  out.append("\r\n");
  return out;
}

std::string_view to_string(ParseError e) {
  switch (e) {
    case ParseError::None: return "ok";
    case ParseError::NoStart: return "no '$' at the start of the line";
    case ParseError::NoChecksum: return "no '*hh' checksum at the end of the line";
    case ParseError::BadChecksum: return "checksum mismatch";
    case ParseError::WrongSentence: return "not the expected sentence";
    case ParseError::FieldCount: return "wrong number of fields";
    case ParseError::BadNumber: return "field is not a finite number";
    case ParseError::OutOfRange: return "field value out of range";
    case ParseError::MissingField: return "required field is empty";
    case ParseError::NoDate: return "time of day without a known UTC date (no RMC/ZDA and no date given)";
    case ParseError::BadHeader: return "header row lacks a required column";
    case ParseError::Unsupported: return "message cannot be converted with the given options";
    case ParseError::Overlong: return "line longer than the length cap";
    case ParseError::Binary: return "damaged line: bytes that are not printable text";
    case ParseError::Cut: return "damaged line: cut short by a '$' or '#' among its bytes";
  }
  return "unknown parse error";
}

Checked check_nmea(std::string_view line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  if (line.empty() || line.front() != '$') return {{}, ParseError::NoStart};
  const auto star = line.rfind('*');
  if (star == std::string_view::npos || line.size() - star != 3) return {{}, ParseError::NoChecksum};
  const int hi = hex_value(line[star + 1]), lo = hex_value(line[star + 2]);
  if (hi < 0 || lo < 0) return {{}, ParseError::NoChecksum};
  const std::string_view body = line.substr(1, star - 1);
  if (nmea_checksum(body) != static_cast<std::uint8_t>(hi << 4 | lo)) return {body, ParseError::BadChecksum};
  return {body, ParseError::None};
}

GtimuParse parse_gtimu(std::string_view line) {
  const Checked c = check_nmea(line);
  if (c.error != ParseError::None) return {std::nullopt, c.error};

  // Talker + sentence, then exactly nine data fields.
  constexpr std::size_t kFields = 9;
  std::array<std::string_view, kFields> f;
  std::string_view rest = c.body;
  auto comma = rest.find(',');
  const std::string_view type = rest.substr(0, comma);
  if (type != "GTIMU") return {std::nullopt, ParseError::WrongSentence};
  if (comma == std::string_view::npos) return {std::nullopt, ParseError::FieldCount};
  rest.remove_prefix(comma + 1);
  std::size_t count = 0;
  while (true) {
    comma = rest.find(',');
    if (count == kFields) return {std::nullopt, ParseError::FieldCount};
    f[count++] = rest.substr(0, comma);
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  if (count != kFields) return {std::nullopt, ParseError::FieldCount};

  long week = 0;
  if (!parse_long(f[0], week)) return {std::nullopt, ParseError::BadNumber};
  double v[7];  // tow, gx, gy, gz, ax, ay, az
  for (int k = 0; k < 7; ++k) {
    if (!parse_double(f[static_cast<std::size_t>(k) + 1], v[k]) || !std::isfinite(v[k]))
      return {std::nullopt, ParseError::BadNumber};
  }
  // Temperature: an empty field means the terminal has no temperature sensor.
  double temp = std::numeric_limits<double>::quiet_NaN();
  if (!f[8].empty() && (!parse_double(f[8], temp) || !std::isfinite(temp))) return {std::nullopt, ParseError::BadNumber};

  const double tow = v[0];
  if (week < 0 || week > kMaxGpsWeek) return {std::nullopt, ParseError::OutOfRange};
  if (!(tow >= 0.0 && tow < static_cast<double>(core::kSecondsPerWeek))) return {std::nullopt, ParseError::OutOfRange};
  // An acceleration beyond ±1.8e307 g has no finite value in m/s².
  for (int k = 4; k < 7; ++k)
    if (!std::isfinite(v[k] * core::kStandardGravity_mps2)) return {std::nullopt, ParseError::OutOfRange};

  core::ImuSample s;
  s.device_time_ns = core::gps_time_from_week_tow(static_cast<int>(week), tow);
  s.gyro_radps = {core::dps_to_radps(v[1]), core::dps_to_radps(v[2]), core::dps_to_radps(v[3])};
  s.accel_mps2 = {v[4] * core::kStandardGravity_mps2, v[5] * core::kStandardGravity_mps2, v[6] * core::kStandardGravity_mps2};
  s.temperature_c = temp;
  return {s, ParseError::None};
}

std::string format_gtimu(const core::ImuSample& s) {
  // Round the time tag to 0.1 ms in integers, so that a TOW that rounds up to
  // 604800.000 carries into the next week instead of being printed. Three
  // decimals as the real terminal writes them on whole milliseconds; a fourth
  // when the tag falls between them (2 kHz: every other sample), so that no two
  // samples share a tag.
  if (s.device_time_ns < 0) throw std::invalid_argument("$GTIMU: time tag before the GPS epoch cannot be formatted");
  const core::GpsTimeNs t = s.device_time_ns;
  const std::int64_t units = (t + 50'000) / 100'000;  // 0.1 ms
  constexpr std::int64_t kUnitsPerWeek = core::kSecondsPerWeek * 10'000;
  const std::int64_t week = units / kUnitsPerWeek, tow_units = units % kUnitsPerWeek;
  const std::int64_t tow_ms = tow_units / 10, tenth_ms = tow_units % 10;

  std::string body;
  body.reserve(96);
  body.append("GTIMU,");
  append_int(body, week);
  body.push_back(',');
  append_int(body, tow_ms / 1000);
  body.push_back('.');
  const auto frac = tow_ms % 1000;
  body.push_back(static_cast<char>('0' + frac / 100));
  body.push_back(static_cast<char>('0' + frac / 10 % 10));
  body.push_back(static_cast<char>('0' + frac % 10));
  if (tenth_ms != 0) body.push_back(static_cast<char>('0' + tenth_ms));
  for (int i = 0; i < 3; ++i) {
    body.push_back(',');
    append_fixed(body, core::radps_to_dps(s.gyro_radps[i]), 4);
  }
  for (int i = 0; i < 3; ++i) {
    body.push_back(',');
    append_fixed(body, s.accel_mps2[i] / core::kStandardGravity_mps2, 4);
  }
  body.push_back(',');
  if (std::isfinite(s.temperature_c)) append_fixed(body, s.temperature_c, 1);
  return nmea_frame(body);
}

}  // namespace navcal::drivers::formats
