#pragma once
// NMEA 0183 framing and the $GTIMU sentence. No sockets here: bytes in, lines
// and samples out, so parsers are testable and fuzzable on their own.
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>

#include "navcal/core/imu_sample.hpp"

namespace navcal::drivers::formats {

/// XOR of every byte between '$' and '*' (exclusive). `body` excludes both.
std::uint8_t nmea_checksum(std::string_view body);

/// "$" + body + "*" + two upper-case hex digits + "\r\n".
std::string nmea_frame(std::string_view body);

/// Splits a byte stream into lines. A line ends at "\n", "\r\n" or a lone
/// "\r" (all three occur in terminal logs); the terminator is not part of the
/// line. Two modes:
///  - StartCharacter (NMEA, NovAtel ASCII): a line starts at '$' or '#'; bytes
///    before a start character are skipped and counted (resync), and a start
///    character inside a line begins a new line (the unterminated fragment
///    before it is skipped: a sentence cut short by a glitch must not swallow
///    the good sentence that follows it);
///  - AnyLine (CSV, text exports): every non-empty line is a line.
/// A line longer than `max_line` bytes is dropped up to its terminator and
/// counted. The result is independent of how the stream is split across
/// push() calls; lines wholly inside one chunk are passed without a copy.
class LineFramer {
 public:
  enum class Mode : std::uint8_t { StartCharacter, AnyLine };
  explicit LineFramer(std::size_t max_line = 512, Mode mode = Mode::StartCharacter) : max_line_(max_line), mode_(mode) {}
  /// Feed bytes; `on_line(std::string_view)` receives each complete line.
  template <class OnLine>
  void push(std::string_view bytes, OnLine&& on_line);
  /// End of stream: an unterminated last line (a file without a final
  /// newline) is passed to `on_line` as well.
  template <class OnLine>
  void finish(OnLine&& on_line);
  std::uint64_t overlong() const { return overlong_; }
  std::uint64_t skipped_bytes() const { return skipped_; }
  /// 1-based number of the physical line last passed to `on_line` (valid
  /// inside the callback): terminators seen before it + 1.
  std::uint64_t line_number() const { return line_number_; }
  /// True inside `on_line` when this line began at a start character inside an
  /// unterminated line: the fragment before it on the same physical line (a
  /// line cut short, skipped) was damaged. StartCharacter mode only.
  bool follows_cut() const { return follows_cut_; }
  /// Fragments skipped so (cut short by a start character).
  std::uint64_t cut_lines() const { return cut_lines_; }

 private:
  enum Class : std::uint8_t { kOther, kLf, kCr, kStart };
  static Class classify(char c) {
    switch (c) {
      case '\n': return kLf;
      case '\r': return kCr;
      case '$':
      case '#': return kStart;
      default: return kOther;
    }
  }
  // First index ≥ k holding a terminator (or, in StartCharacter mode, a start
  // character); n if none. Eight bytes at a time (SWAR), then byte by byte.
  std::size_t scan(const char* p, std::size_t k, std::size_t n) const {
    constexpr std::uint64_t kOnes = 0x0101010101010101ULL, kHigh = 0x8080808080808080ULL;
    const auto has_zero = [](std::uint64_t v) { return (v - kOnes) & ~v & kHigh; };
    const bool starts = mode_ == Mode::StartCharacter;
    while (k + 8 <= n) {
      std::uint64_t w;
      std::memcpy(&w, p + k, 8);
      std::uint64_t hit = has_zero(w ^ (kOnes * '\n')) | has_zero(w ^ (kOnes * '\r'));
      if (starts) hit |= has_zero(w ^ (kOnes * '$')) | has_zero(w ^ (kOnes * '#'));
      if (hit) break;
      k += 8;
    }
    if (starts) {
      while (k < n && classify(p[k]) == kOther) ++k;
    } else {
      while (k < n && p[k] != '\n' && p[k] != '\r') ++k;
    }
    return k;
  }
  // Counts one terminator; the LF of a CRLF pair is not a second one.
  void count_terminator(Class c) {
    if (!(c == kLf && prev_cr_)) ++terminators_;
    prev_cr_ = (c == kCr);
  }

  std::size_t max_line_;
  Mode mode_;
  std::string buf_;
  bool in_line_ = false;
  bool discarding_ = false;
  bool lf_pending_ = false;  // the last byte was a CR that ended a line: a following LF belongs to it
  bool prev_cr_ = false;     // the last byte was a CR (for line counting)
  bool cut_ = false;         // the line being framed follows a cut fragment
  bool follows_cut_ = false;
  std::uint64_t overlong_ = 0, skipped_ = 0, terminators_ = 0, line_number_ = 0, cut_lines_ = 0;
};

template <class OnLine>
void LineFramer::push(std::string_view bytes, OnLine&& on_line) {
  const char* p = bytes.data();
  const std::size_t n = bytes.size();
  std::size_t i = 0;
  while (i < n) {
    if (lf_pending_) {
      lf_pending_ = false;
      if (p[i] == '\n') {
        prev_cr_ = false;
        ++i;
        continue;
      }
    }
    if (discarding_) {
      while (i < n && classify(p[i]) != kLf && classify(p[i]) != kCr) ++i;
      if (i == n) return;
      const Class c = classify(p[i]);
      count_terminator(c);
      lf_pending_ = (c == kCr);
      discarding_ = false;
      ++i;
      continue;
    }
    bool fresh = false;  // the line starts at p[i]
    if (!in_line_) {
      std::size_t j = i;
      if (mode_ == Mode::StartCharacter) {
        for (; j < n; ++j) {
          const Class c = classify(p[j]);
          if (c == kStart) break;
          if (c == kOther) prev_cr_ = false;
          else count_terminator(c);
        }
        skipped_ += j - i;
      } else {
        for (; j < n; ++j) {
          const Class c = classify(p[j]);
          if (c != kLf && c != kCr) break;
          count_terminator(c);
        }
      }
      if (j == n) return;
      i = j;
      in_line_ = true;
      fresh = true;
      prev_cr_ = false;
      buf_.clear();
    }
    // [i, k) holds no terminator and (StartCharacter mode) no further start.
    const std::size_t k = scan(p, fresh ? i + 1 : i, n);
    const std::size_t len = buf_.size() + (k - i);
    if (len > max_line_) {
      ++overlong_;
      cut_ = false;  // the overlong line is what this physical line counts as
      in_line_ = false;
      buf_.clear();
      const Class c = k < n ? classify(p[k]) : kOther;
      if (c == kLf || c == kCr) {
        count_terminator(c);
        lf_pending_ = (c == kCr);
        i = k + 1;
      } else {
        discarding_ = true;
        i = k;
      }
      continue;
    }
    if (k == n) {
      buf_.append(p + i, k - i);
      return;
    }
    const Class c = classify(p[k]);
    if (c == kLf || c == kCr) {
      std::string_view line;
      if (buf_.empty()) {
        line = std::string_view(p + i, k - i);  // zero-copy: the whole line is in this chunk
      } else {
        buf_.append(p + i, k - i);
        line = buf_;
      }
      line_number_ = terminators_ + 1;
      in_line_ = false;
      follows_cut_ = cut_;
      cut_ = false;
      on_line(line);
      buf_.clear();
      count_terminator(c);
      lf_pending_ = (c == kCr);
      i = k + 1;
    } else {
      // A new start character inside an unterminated line.
      skipped_ += len;
      ++cut_lines_;
      cut_ = true;
      in_line_ = false;
      buf_.clear();
      i = k;
    }
  }
}

template <class OnLine>
void LineFramer::finish(OnLine&& on_line) {
  if (in_line_ && !discarding_ && !buf_.empty()) {
    line_number_ = terminators_ + 1;
    const std::string line = std::move(buf_);
    in_line_ = false;
    follows_cut_ = cut_;
    cut_ = false;
    on_line(std::string_view(line));
  }
  in_line_ = false;
  discarding_ = false;
  cut_ = false;
  buf_.clear();
}

/// Why a line was rejected. The record reader counts rejections by this reason.
enum class ParseError : std::uint8_t {
  None,
  NoStart,        ///< no '$' / '#' where the line must start
  NoChecksum,     ///< no '*hh' checksum (NMEA) or '*hhhhhhhh' CRC (NovAtel)
  BadChecksum,    ///< checksum or CRC mismatch
  WrongSentence,  ///< not the sentence / message the parser was asked for
  FieldCount,     ///< wrong number of fields
  BadNumber,      ///< a field is not a finite number (text, NaN, inf, overflow)
  OutOfRange,     ///< a number outside its valid range (latitude > 90°, TOW ≥ 604800 s, …)
  MissingField,   ///< a field the record needs is empty
  NoDate,         ///< a time-of-day-only epoch whose UTC date never became known
  BadHeader,      ///< a text header without the columns the format needs
  Unsupported,    ///< a known message that cannot be converted with the given options
  Overlong,       ///< a line longer than the framer's cap
  Binary,         ///< a sentence or log line holding bytes that are not printable ASCII (damaged in transit)
  Cut,            ///< a sentence or log cut short: a start character among its bytes began another line
};
inline constexpr std::size_t kParseErrorCount = static_cast<std::size_t>(ParseError::Cut) + 1;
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
/// real terminal's output — except that a time tag between whole milliseconds
/// gets a fourth TOW decimal (0.1 ms), so that samples at 2 kHz keep distinct tags.
std::string format_gtimu(const core::ImuSample& s);

}  // namespace navcal::drivers::formats
