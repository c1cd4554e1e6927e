#pragma once
// The sbgCenter text export of the specification's Appendix D:
//   # Exporter with the sbgCenter application          (comment lines: '#')
//   GPS Time (S)<TAB>Roll<TAB>Pitch<TAB>Yaw<TAB>Latitude<TAB>Longitude<TAB>Altitude MSL (m)
//   910.540<TAB>-1.773<TAB>9.946<TAB>154.857<TAB>39.000000000<TAB>116.000000000<TAB>70.000
// Columns are found by header name (case-insensitive), in any order, and only
// `GPS Time (S)` is required; the others fill the NavEpoch fields they name
// (angles in degrees, lat/lon in degrees, altitude above MSL: NavEpoch::height_m
// then holds MSL height). Recognised besides Appendix D's seven:
// `Velocity North (m/s)`, `Velocity East (m/s)`, `Velocity Down (m/s)`,
// `Velocity Up (m/s)`. Unknown columns are skipped.
// Separators: a header with tabs is split at tabs (names may hold spaces) and
// so are the rows; a header without tabs is matched against the known names
// word by word and rows are split at runs of spaces.
// Time: `GPS Time (S)` is GPS seconds of week; the export carries no week, so
// the week is an option (0 by default: time tags are then seconds since week 0,
// like a terminal that does not know the week yet).
#include <array>
#include <cstdint>
#include <string_view>

#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/formats/parse_result.hpp"

namespace navcal::drivers::formats {

struct SbgTextOptions {
  long gps_week = 0;  ///< GPS week of the record (the export gives only seconds)
};

class SbgTextParser {
 public:
  explicit SbgTextParser(SbgTextOptions options = {}) : opt_(options) {}

  /// One line (terminator optional). Comment, blank and header lines give
  /// neither a value nor a fault; a header without `GPS Time (S)` gives
  /// BadHeader, and so does every data row after it.
  Parsed<core::NavEpoch> parse_line(std::string_view line);

  bool has_header() const { return header_ok_; }
  /// True for a line that looks like this format's header row.
  static bool looks_like_header(std::string_view line);

  enum Column : std::uint8_t { kTime, kRoll, kPitch, kYaw, kLat, kLon, kAltMsl, kVn, kVe, kVd, kVu, kColumnCount, kSkip };
  /// Columns a header may have; a wider header gives BadHeader.
  static constexpr std::size_t kMaxColumns = 64;

 private:
  bool parse_header(std::string_view line);

  SbgTextOptions opt_;
  bool header_seen_ = false, header_ok_ = false, tabs_ = false;
  std::array<Column, kMaxColumns> columns_{};
  std::size_t column_count_ = 0;
};

}  // namespace navcal::drivers::formats
