#pragma once
// navcal's own CSV records, one header row then one row per epoch/sample:
//   navigation: gps_week,gps_tow_s,lat_deg,lon_deg,height_m,ve_mps,vn_mps,vu_mps,heading_deg,pitch_deg,roll_deg
//               [,solution]
//   IMU:        gps_week,gps_tow_s,gyro_x_dps,gyro_y_dps,gyro_z_dps,accel_x_mps2,accel_y_mps2,accel_z_mps2
// Reading: columns are found by header name, in any order; gps_week and
// gps_tow_s are required, the others fill what they name when present (an
// empty cell is NaN); unknown columns are skipped; a header with any gyro_* or
// accel_* column makes an IMU record, otherwise a navigation record. Lines
// starting with '#' are comments; spaces around cells are ignored; a UTF-8
// byte-order mark is skipped.
// `solution` is the terminal's solution type by name (core::to_string of
// NavSolution: none, single, dgnss, rtk-float, rtk-fixed, inertial; empty or
// "unknown" when the format does not say). A record without the column (the
// truth, files written before it existed) reads as Unknown.
// Writing: exactly the columns above, `solution` when asked for (a record that
// carries a solution type; write_nav_csv decides so); NaN is an empty cell; the TOW is written
// from the integer ns time tag (exact, trailing zeros trimmed to 3 decimals);
// fixed decimals: lat/lon 10 (≈ 11 µm), height 4, velocity 4, angles 7, gyro
// (°/s) and accel (m/s²) 9. Heading is written in [0, 360).
#include <array>
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/formats/parse_result.hpp"

namespace navcal::drivers::formats {

inline constexpr std::string_view kNavCsvHeader =
    "gps_week,gps_tow_s,lat_deg,lon_deg,height_m,ve_mps,vn_mps,vu_mps,heading_deg,pitch_deg,roll_deg";
/// kNavCsvHeader with the solution column.
inline constexpr std::string_view kNavCsvSolutionHeader =
    "gps_week,gps_tow_s,lat_deg,lon_deg,height_m,ve_mps,vn_mps,vu_mps,heading_deg,pitch_deg,roll_deg,solution";
inline constexpr std::string_view kImuCsvHeader =
    "gps_week,gps_tow_s,gyro_x_dps,gyro_y_dps,gyro_z_dps,accel_x_mps2,accel_y_mps2,accel_z_mps2";

enum class CsvKind : std::uint8_t { Unknown, Nav, Imu };

struct CsvRow {
  CsvKind kind = CsvKind::Unknown;  ///< Unknown: no row (comment, blank, header, or a fault)
  core::NavEpoch nav;
  core::ImuSample imu;
  LineFault fault;
};

class NavcalCsvParser {
 public:
  /// One line (terminator optional). The first non-comment line is the header.
  CsvRow parse_line(std::string_view line);
  CsvKind kind() const { return kind_; }
  /// True for a line that looks like this format's header row.
  static bool looks_like_header(std::string_view line);

  enum Column : std::uint8_t {
    kWeek, kTow, kLat, kLon, kHeight, kVe, kVn, kVu, kHeading, kPitch, kRoll,
    kGx, kGy, kGz, kAx, kAy, kAz, kTemp, kSolution, kColumnCount, kSkip
  };

 private:
  bool parse_header(std::string_view line);
  static constexpr std::size_t kMaxColumns = 64;
  bool header_seen_ = false, header_ok_ = false;
  CsvKind kind_ = CsvKind::Unknown;
  std::array<Column, kMaxColumns> columns_{};
  std::size_t column_count_ = 0;
};

/// One row with its "\n", appended to `out` (no allocation when `out` has room);
/// with `solution`, the solution column too (empty for Unknown).
/// Throws std::invalid_argument for a time tag before the GPS epoch.
void append_nav_csv_row(std::string& out, const core::NavEpoch& e, bool solution = false);
void append_imu_csv_row(std::string& out, const core::ImuSample& s);

/// `v` as std::to_chars(fixed, decimals) writes it and std::from_chars reads it
/// back, "-0.00" written as "0.00" (decimals 0…15; NaN stays NaN, ±inf stays
/// ±inf, a value whose text would pass 63 characters is written empty and reads
/// as NaN). Without the text where the result is certain: a few nanoseconds a
/// value, with the text itself for ties, near-ties and values beyond 2^52 units.
double fixed_round_trip(double v, int decimals);

/// The epoch exactly as append_nav_csv_row writes it and NavcalCsvParser reads
/// it back, without the text: every cell at its fixed decimals, the heading in
/// [0, 360), the solution type kept, every field the CSV does not carry at its
/// default. nullopt where the row cannot be written or the reader refuses it:
/// a time tag before the GPS epoch or past week kMaxGpsWeek, an infinite value,
/// an angle out of range. For reading a stored stream as its export reads.
std::optional<core::NavEpoch> nav_csv_round_trip(const core::NavEpoch& e);

/// Header + rows; the solution column when an epoch carries a solution type
/// (other than Unknown).
void write_nav_csv(std::ostream& os, std::span<const core::NavEpoch> epochs);
void write_imu_csv(std::ostream& os, std::span<const core::ImuSample> samples);

}  // namespace navcal::drivers::formats
