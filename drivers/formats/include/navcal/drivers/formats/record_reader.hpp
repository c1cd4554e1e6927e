#pragma once
// One entry point for every record format: bytes (a whole file, or a stream
// in chunks) → navigation epochs and/or IMU samples, the format that was read,
// and what was rejected and why. This is what `navcal convert` and
// `navcal analyze … --format` call.
//
//   auto r = read_record(file_stream, Format::Auto, {});
//   if (!r.ok()) fail(r.error);               // format not detected, header unusable
//   use(r.nav, r.imu); report(r.summary());   // counts by reason + first diagnostics
//
// Formats (names as on the command line):
//   gpfpd    $GPFPD navigation + $GTIMU IMU lines (other '$'/'#' lines ignored)
//   nmea     NMEA 0183 GGA/RMC/VTG/HDT/GST/ZDA merged per epoch, + $GTIMU IMU
//   inspvax  NovAtel ASCII INSPVAA/INSPVAXA (+ RAWIMUA/CORRIMUDATAA IMU)
//   sbg      sbgCenter text export (Appendix D)
//   csv      navcal CSV (navigation or IMU, by header)
//   auto     detected from the first lines (see detect_format)
// Nav epochs with the same time tag are merged into one (e.g. INSPVAA and
// INSPVAXA of one epoch): the later record fills fields the earlier left NaN.
#include <array>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/formats/novatel.hpp"
#include "navcal/drivers/formats/time_tags.hpp"

namespace navcal::drivers::formats {

enum class Format : std::uint8_t { Auto, Gpfpd, Inspvax, Sbg, Nmea, Csv };

/// "auto", "gpfpd", "inspvax", "sbg", "nmea", "csv".
std::string_view to_string(Format f);
/// Inverse of to_string (case-sensitive); nullopt for an unknown name.
std::optional<Format> parse_format(std::string_view name);

/// The format of a record from its first bytes, looking at up to `max_lines`
/// lines: $GPFPD/$GTIMU → gpfpd; '#' NovAtel ASCII log → inspvax; NMEA
/// GGA/RMC/VTG/HDT/GST/ZDA → nmea; a `GPS Time (S)` header → sbg; a
/// gps_week,gps_tow_s header → csv (in this order of precedence). nullopt
/// when nothing fits.
std::optional<Format> detect_format(std::string_view head, std::size_t max_lines = 64);

struct ReadOptions {
  int leap_seconds = kDefaultGpsUtcLeapSeconds;  ///< GPST − UTC [s], for NMEA UTC times
  std::optional<UtcDate> utc_date;               ///< UTC date of the first NMEA epoch when the record has no RMC/ZDA
  long sbg_gps_week = 0;                         ///< GPS week of an sbgCenter export (it carries seconds only)
  std::optional<long> reference_week;            ///< resolve 10-bit (mod 1024) weeks 1…1023 to the nearest full week
  GpfpdStatusMap gpfpd_status = GpfpdStatusMap::defaults();
  NovatelImuScale novatel_imu;                   ///< RAWIMUA/CORRIMUDATAA conversion
  std::size_t max_line = 4096;                   ///< longer lines are dropped and counted (Overlong)
  std::size_t max_diagnostics = 50;              ///< rejected lines described in full (the rest only counted)
  std::size_t detect_bytes = 64 * 1024;          ///< bytes buffered for Format::Auto before deciding
};

/// One rejected line, described for a person.
struct LineDiagnostic {
  std::uint64_t line = 0;  ///< 1-based physical line number
  ParseError error = ParseError::None;
  int field = 0;           ///< 1-based field (0: the line as a whole)
  std::string field_name;
  std::string text() const;  ///< "line 12, field 3 (latitude): field value out of range"
};

struct RecordStats {
  std::uint64_t lines = 0;     ///< lines framed
  std::uint64_t accepted = 0;  ///< lines that produced or completed a record
  std::uint64_t ignored = 0;   ///< comments, headers, sentences of other types, untimed NMEA sentences with no epoch
  std::array<std::uint64_t, kParseErrorCount> rejected{};  ///< by ParseError (NoDate counts epochs, not lines)
  std::uint64_t skipped_bytes = 0;  ///< garbage between lines (resync)
  std::uint64_t rejected_total() const;
  std::uint64_t rejected_for(ParseError e) const { return rejected[static_cast<std::size_t>(e)]; }
};

struct ParsedRecord {
  Format format = Format::Auto;  ///< the format read; Auto when it could not be detected
  std::vector<core::NavEpoch> nav;
  std::vector<core::ImuSample> imu;
  RecordStats stats;
  std::vector<LineDiagnostic> diagnostics;  ///< the first ReadOptions::max_diagnostics rejections
  std::string error;                        ///< non-empty when the record as a whole could not be read
  bool ok() const { return error.empty(); }
  /// Multi-line text: format, counts, rejections by reason, first diagnostics.
  std::string summary() const;
};

/// Streaming form: push bytes in any chunking, then finish().
class RecordReader {
 public:
  explicit RecordReader(Format format = Format::Auto, ReadOptions options = {});
  ~RecordReader();
  RecordReader(RecordReader&&) noexcept;
  RecordReader& operator=(RecordReader&&) noexcept;

  /// Capacity hint: about how many lines the input holds (read_record counts
  /// them), so the output vectors are allocated once instead of growing.
  void expect_lines(std::size_t lines);
  void push(std::string_view bytes);
  /// Flushes pending epochs and returns the result; the reader is spent.
  ParsedRecord finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

ParsedRecord read_record(std::string_view data, Format format = Format::Auto, const ReadOptions& options = {});
/// A seekable stream of known size up to 1 GiB is read whole and parsed as
/// above; other streams are parsed in 1 MiB chunks.
ParsedRecord read_record(std::istream& in, Format format = Format::Auto, const ReadOptions& options = {});

/// Fills the NaN / unknown fields of `into` from `from` (same epoch).
void merge_epoch(core::NavEpoch& into, const core::NavEpoch& from);

}  // namespace navcal::drivers::formats
