#pragma once
// The turntable raw record CSV — the layout `navcal analyze imu` reads and
// `navcal export record` / GET /api/v1/jobs/{id}/record.csv write
// (server/jobs/record_export.hpp):
//
//   time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps,gyro_y_dps,gyro_z_dps,
//   accel_x_mps2,accel_y_mps2,accel_z_mps2
//
// Columns are found by header name (spaces around names ignored), in any order;
// all twelve are required, other columns are skipped. Lines starting with '#'
// and blank lines are skipped; a UTF-8 byte-order mark is skipped; CRLF is accepted.
// Units at the edge, converted here into core::TurntableRow's SI and radians:
// heading_deg [°] (table azimuth, clockwise seen from above), rate_dps [°/s]
// (right-handed about up), gyro_*_dps [°/s], accel_*_mps2 [m/s²], time_s [s].
//
// Unlike the navigation formats (which drop and count damaged lines), a
// calibration record is all-or-nothing: the first bad line throws
// TurntableRecordError naming the source, the 1-based line and the column —
// a non-finite or non-numeric number, an unknown test or orientation, an empty
// step name, a wrong number of cells, a time that does not increase within a
// step, a step that changes its test or orientation. A certificate must never
// rest on a record with a silently skipped line.
#include <cstddef>
#include <functional>
#include <iosfwd>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "navcal/core/turntable_analysis.hpp"

namespace navcal::drivers::formats {

/// The twelve column names, in the order navcal writes them.
inline constexpr std::string_view kTurntableRecordColumns[] = {
    "time_s",     "step",       "test",       "orientation",  "heading_deg",  "rate_dps",
    "gyro_x_dps", "gyro_y_dps", "gyro_z_dps", "accel_x_mps2", "accel_y_mps2", "accel_z_mps2"};

/// A bad turntable record: what() is "<source>: line L, column C: <problem>"
/// (column omitted for problems of the line as a whole).
class TurntableRecordError : public std::invalid_argument {
 public:
  TurntableRecordError(std::string source, std::size_t line, std::string column, const std::string& problem);
  const std::string& source() const { return source_; }
  std::size_t line() const { return line_; }        ///< 1-based; 0 when the record as a whole is at fault
  const std::string& column() const { return column_; }  ///< header name; empty for the whole line

 private:
  std::string source_;
  std::size_t line_;
  std::string column_;
};

struct TurntableRecordReadOptions {
  /// Called now and then with the bytes parsed so far and the total (for a
  /// progress display); may be empty.
  std::function<void(std::size_t done_bytes, std::size_t total_bytes)> progress;
};

/// Parses a whole record. `source` names it in error messages (the file name).
/// Throws TurntableRecordError (see the header comment); an empty record (header
/// only) is not an error here and gives no rows.
std::vector<core::TurntableRow> parse_turntable_record(std::string_view text, std::string_view source,
                                                       const TurntableRecordReadOptions& options = {});
/// Reads the stream to its end, then parses it as above.
std::vector<core::TurntableRow> read_turntable_record(std::istream& in, std::string_view source,
                                                      const TurntableRecordReadOptions& options = {});

/// The header line (the twelve column names, comma-separated, no terminator).
std::string turntable_record_header();
/// One row as a CSV line ending in "\n", numbers in their shortest round-trip
/// form (parse_turntable_record gives back the same doubles, up to the degree
/// conversions). The step name must not contain a comma or a line break
/// (std::invalid_argument otherwise).
std::string format_turntable_row(const core::TurntableRow& row);
/// The header and every row.
void write_turntable_record(std::ostream& out, std::span<const core::TurntableRow> rows);

}  // namespace navcal::drivers::formats
