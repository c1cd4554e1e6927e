#pragma once
// NMEA 0183 sentences GGA, RMC, VTG, HDT, GST, ZDA (any talker: GP, GN, GL,
// GA, GB, BD, …) and the terminal's $GPFPD, plus the assembler that merges the
// sentences of one epoch into one core::NavEpoch. Framing and the XOR checksum
// are those of nmea.hpp ($GTIMU lives there too).
//
// Units on output: radians, metres, m/s (knots and km/h converted here).
// Angles from the sentences: heading/course in [0, 2π).
//
// Time: NMEA sentences carry UTC time of day; only RMC and ZDA carry the date.
// NmeaEpochAssembler turns (date, time of day) into GPST with the leap-second
// offset of NmeaEpochOptions (18 s by default). How the date of an epoch is
// found, in order:
//   1. a RMC or ZDA sentence of the same epoch (same time of day);
//   2. the last date seen, advanced by one day when the time of day falls back
//      by more than 12 h (midnight rollover);
//   3. NmeaEpochOptions::date, the UTC date of the first epoch, when given;
//   4. otherwise the epoch is held (up to max_undated_epochs) until a date
//      arrives, and back-dated from it (again with midnight rollover); epochs
//      still undated at the end of the stream are dropped and counted.
#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/formats/parse_result.hpp"
#include "navcal/drivers/formats/time_tags.hpp"

namespace navcal::drivers::formats {

enum class NmeaSentence : std::uint8_t { Gga, Rmc, Vtg, Hdt, Gst, Zda, Gpfpd, Gtimu, Other };

/// The sentence type from a checked body ("GNGGA,…" → Gga). Talker ids are
/// any two characters; proprietary and unknown sentences give Other.
NmeaSentence nmea_sentence_type(std::string_view body);

inline constexpr double kKnot_mps = 1852.0 / 3600.0;

struct NmeaGga {
  std::int64_t utc_ns_of_day = 0;
  double lat_rad = core::NavEpoch::kNaN;  ///< NaN when the receiver has no fix (quality 0, empty fields)
  double lon_rad = core::NavEpoch::kNaN;
  int quality = 0;                        ///< 0 invalid, 1 GPS, 2 DGPS, 3 PPS, 4 RTK fixed, 5 RTK float, 6 dead reckoning, 7 manual, 8 simulator, 9 SBAS
  int satellites = -1;
  double hdop = core::NavEpoch::kNaN;
  double altitude_msl_m = core::NavEpoch::kNaN;      ///< antenna altitude above mean sea level (geoid)
  double geoid_separation_m = core::NavEpoch::kNaN;  ///< geoid above ellipsoid; ellipsoidal h = MSL + separation
  double dgps_age_s = core::NavEpoch::kNaN;
};

struct NmeaRmc {
  std::int64_t utc_ns_of_day = 0;
  bool valid = false;                     ///< status 'A'; 'V' = navigation receiver warning
  double lat_rad = core::NavEpoch::kNaN;
  double lon_rad = core::NavEpoch::kNaN;
  double speed_mps = core::NavEpoch::kNaN;   ///< speed over ground
  double course_rad = core::NavEpoch::kNaN;  ///< course over ground, true (track, not heading)
  std::optional<UtcDate> date;
  char mode = '\0';                       ///< NMEA 2.3 mode indicator, '\0' when absent
};

struct NmeaVtg {
  double course_rad = core::NavEpoch::kNaN;  ///< course over ground, true
  double speed_mps = core::NavEpoch::kNaN;
  char mode = '\0';
};

struct NmeaHdt {
  double heading_rad = core::NavEpoch::kNaN;  ///< true heading
};

struct NmeaGst {
  std::int64_t utc_ns_of_day = 0;
  double rms_m = core::NavEpoch::kNaN;        ///< RMS of the pseudorange residuals
  double semi_major_m = core::NavEpoch::kNaN;
  double semi_minor_m = core::NavEpoch::kNaN;
  double orientation_rad = core::NavEpoch::kNaN;
  double lat_sigma_m = core::NavEpoch::kNaN;
  double lon_sigma_m = core::NavEpoch::kNaN;
  double alt_sigma_m = core::NavEpoch::kNaN;
};

struct NmeaZda {
  std::int64_t utc_ns_of_day = 0;
  UtcDate date;
  int zone_hours = 0;    ///< local zone (informative; times stay UTC)
  int zone_minutes = 0;
};

/// Full lines ("$GNGGA,…*hh", terminator optional); the checksum is required.
Parsed<NmeaGga> parse_gga(std::string_view line);
Parsed<NmeaRmc> parse_rmc(std::string_view line);
Parsed<NmeaVtg> parse_vtg(std::string_view line);
Parsed<NmeaHdt> parse_hdt(std::string_view line);
Parsed<NmeaGst> parse_gst(std::string_view line);
Parsed<NmeaZda> parse_zda(std::string_view line);

/// The same on a body already checked by check_nmea (no '$', no '*hh').
Parsed<NmeaGga> parse_gga_body(std::string_view body);
Parsed<NmeaRmc> parse_rmc_body(std::string_view body);
Parsed<NmeaVtg> parse_vtg_body(std::string_view body);
Parsed<NmeaHdt> parse_hdt_body(std::string_view body);
Parsed<NmeaGst> parse_gst_body(std::string_view body);
Parsed<NmeaZda> parse_zda_body(std::string_view body);

/// GGA quality → solution type.
core::NavSolution solution_from_gga_quality(int quality);
/// RMC/VTG mode indicator → solution type (Unknown for '\0' and unknown letters).
core::NavSolution solution_from_nmea_mode(char mode);

// ---------------------------------------------------------------- $GPFPD

/// The low nibble of the $GPFPD status byte is the terminal's system state;
/// the high nibble names the satellite system (0 GPS, 1 BDS, 2 both) and does
/// not change the solution type. Default map (navcal's reading of the
/// terminal manuals; replace it for a terminal that documents others):
///   0 initialising, 1 coarse alignment → None; 2 fine alignment / inertial
///   navigation without GNSS → InertialOnly; 3 GNSS position, 4 GNSS position
///   and dual-antenna heading → Single; 5 RTK → RtkFixed; 0xB differential
///   (RTK) heading → RtkFixed; 0xC dynamic alignment → None; others Unknown.
/// No manufacturer's manual could be consulted for this table; the public
/// sources at hand agree with it as far as they go (0x04, 0x05 and 0x0B are the
/// states a terminal with an RTK base station reports in normal operation).
/// `navcal analyze … --gpfpd-status 7=inertial,…` replaces entries.
struct GpfpdStatusMap {
  std::array<core::NavSolution, 16> by_low_nibble;
  static GpfpdStatusMap defaults();
};

/// $GPFPD,week,tow,heading°,pitch°,roll°,lat°,lon°,alt m,Ve,Vn,Vu m/s,baseline m,NSV1,NSV2,status*hh
struct Gpfpd {
  core::NavEpoch epoch;       ///< t, attitude, position, velocity, solution, satellites (= NSV1)
  std::uint8_t status = 0;    ///< the raw status byte (two hex digits)
  double baseline_m = core::NavEpoch::kNaN;  ///< dual-antenna baseline length
  int nsv1 = -1, nsv2 = -1;   ///< satellites of antenna 1 and 2
};

/// Week 0 means "time not yet known" (as for $GTIMU): the TOW is kept as
/// seconds since week 0. Empty numeric fields (a terminal before its first
/// fix) become NaN; week, TOW and status are required.
Parsed<Gpfpd> parse_gpfpd(std::string_view line, const GpfpdStatusMap& status_map = GpfpdStatusMap::defaults());
Parsed<Gpfpd> parse_gpfpd_body(std::string_view body, const GpfpdStatusMap& status_map = GpfpdStatusMap::defaults());

/// Formats an epoch as a $GPFPD line with checksum and "\r\n" (3 decimals for
/// TOW and angles, 8 for lat/lon, 2 for altitude, 3 for velocity).
std::string format_gpfpd(const core::NavEpoch& e, std::uint8_t status, double baseline_m = 0.0, int nsv2 = 0);

// ---------------------------------------------------------------- assembly

struct NmeaEpochOptions {
  int leap_seconds = kDefaultGpsUtcLeapSeconds;  ///< GPST − UTC [s]
  std::optional<UtcDate> date;                   ///< UTC date of the first epoch, for streams without RMC/ZDA
  std::size_t max_undated_epochs = 4096;         ///< epochs held while waiting for a date
};

/// Merges the sentences of one epoch into one NavEpoch. An epoch is the run of
/// consecutive sentences with the same UTC time of day; sentences without a
/// time (VTG, HDT) belong to the epoch of the time-tagged sentence before them
/// (a second HDT in one epoch starts the next one). Field sources: position
/// and height from GGA (ellipsoidal = MSL + geoid separation when the
/// separation is given, else MSL) or RMC; horizontal velocity from RMC or VTG
/// speed and course (v_up stays NaN: NMEA has no vertical velocity); heading
/// from HDT only (course over ground is not heading); solution from GGA
/// quality, else the RMC/VTG mode; satellites from GGA. First sentence wins
/// for a field. Epochs with no navigation content (ZDA or GST alone) are not
/// emitted but still provide their date.
class NmeaEpochAssembler {
 public:
  explicit NmeaEpochAssembler(NmeaEpochOptions options = {});

  void add(const NmeaGga& s, std::vector<core::NavEpoch>& out);
  void add(const NmeaRmc& s, std::vector<core::NavEpoch>& out);
  void add(const NmeaZda& s, std::vector<core::NavEpoch>& out);
  void add(const NmeaGst& s, std::vector<core::NavEpoch>& out);
  void add(const NmeaVtg& s);
  void add(const NmeaHdt& s);
  /// End of stream: emits the open epoch and what can be dated.
  void finish(std::vector<core::NavEpoch>& out);

  /// Epochs dropped because their date never became known.
  std::uint64_t undated_dropped() const { return undated_dropped_; }
  /// VTG/HDT sentences dropped because no time-tagged sentence preceded them.
  std::uint64_t untimed_dropped() const { return untimed_dropped_; }

 private:
  struct Group {
    std::int64_t tod_ns = 0;
    std::optional<UtcDate> date;
    core::NavEpoch e;
    bool has_content = false;
    bool solution_from_gga = false;
    bool heading_set = false, velocity_set = false;
  };
  void open(std::int64_t tod_ns, std::vector<core::NavEpoch>& out);
  void flush(std::vector<core::NavEpoch>& out);
  void emit(Group& g, const UtcDate& date, std::vector<core::NavEpoch>& out);
  void set_velocity(Group& g, double speed_mps, double course_rad, char mode);

  NmeaEpochOptions opt_;
  Group cur_;
  bool open_ = false;
  Group stash_;  // untimed fields that belong to the next epoch
  bool stash_used_ = false;
  std::optional<UtcDate> last_date_;
  std::int64_t last_tod_ = 0;
  std::deque<Group> undated_;
  std::uint64_t undated_dropped_ = 0, untimed_dropped_ = 0;
};

}  // namespace navcal::drivers::formats
