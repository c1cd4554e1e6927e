#pragma once
// NMEA 0183 framing and the $GTIMU sentence. No sockets here: bytes in, lines
// and samples out, so parsers are testable and fuzzable on their own.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>

#include "navcal/core/imu_sample.hpp"

namespace navcal::drivers::formats {

/// XOR of every byte between '$' and '*' (exclusive). `body` excludes both.
std::uint8_t nmea_checksum(std::string_view body);

/// "$" + body + "*" + two upper-case hex digits + "\r\n".
std::string nmea_frame(std::string_view body);

/// Splits a byte stream into lines starting at '$' (or '#') and ending at
/// "\n" ("\r\n" accepted); bytes before a start character are skipped
/// (resync); a line longer than `max_line` is dropped and counted.
class LineFramer {
 public:
  explicit LineFramer(std::size_t max_line = 512) : max_line_(max_line) {}
  /// Feed bytes; `on_line` receives each complete line without the terminator.
  void push(std::string_view bytes, const std::function<void(std::string_view)>& on_line);
  std::uint64_t overlong() const { return overlong_; }
  std::uint64_t skipped_bytes() const { return skipped_; }

 private:
  std::size_t max_line_;
  std::string buf_;
  bool in_line_ = false;
  bool discarding_ = false;
  std::uint64_t overlong_ = 0, skipped_ = 0;
};

enum class ParseError { None, NoStart, NoChecksum, BadChecksum, WrongSentence, FieldCount, BadNumber, OutOfRange };
std::string_view to_string(ParseError e);

/// Checks '$', the '*hh' checksum, and returns the body between them.
struct Checked {
  std::string_view body;
  ParseError error = ParseError::None;
};
Checked check_nmea(std::string_view line);

/// $GTIMU,week,tow,gx,gy,gz,ax,ay,az,temp*hh — gyro °/s, accel g, temperature °C.
/// Fills device_time_ns (GPS week 0 = time not yet known: the TOW is kept as
/// seconds since week 0, and the sample is still returned), gyro [rad/s],
/// accel [m/s², using 9.80665 m/s² per g], temperature.
struct GtimuParse {
  std::optional<core::ImuSample> sample;
  ParseError error = ParseError::None;
};
GtimuParse parse_gtimu(std::string_view line);

/// Formats one sample as a $GTIMU line (with checksum and "\r\n"), 4 decimals
/// for gyro °/s and accel g, 3 for TOW, 1 for temperature — the precision of the
/// real terminal's output.
std::string format_gtimu(const core::ImuSample& s);

}  // namespace navcal::drivers::formats
