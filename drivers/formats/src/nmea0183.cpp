#include "navcal/drivers/formats/nmea0183.hpp"

#include <cmath>
#include <string>

#include "navcal/core/units.hpp"
#include "text_fields.hpp"

namespace navcal::drivers::formats {
namespace {

using detail::Fields;
using detail::parse_finite;
using detail::parse_long;
using NaNT = core::NavEpoch;

constexpr std::int64_t kTwelveHoursNs = 12 * 3600 * core::kNsPerSecond;

template <class T>
Parsed<T> fail(ParseError e, int field = 0, std::string_view name = {}) {
  return {std::nullopt, {e, field, name}};
}

// Splits a body into the address and up to N data fields; `data` holds the
// fields after the address (data[0] is field 1).
template <std::size_t N>
struct Body {
  Fields<N + 1> all;
  std::size_t size() const { return all.count - 1; }
  std::string_view operator[](std::size_t i) const { return all.f[i + 1]; }
};

template <std::size_t N>
bool split_body(std::string_view body, Body<N>& b) {
  detail::split(body, ',', b.all);
  return !b.all.too_many();
}

// An optional number: empty → NaN (true); otherwise it must be finite.
bool opt_number(std::string_view f, double& out) {
  if (f.empty()) {
    out = NaNT::kNaN;
    return true;
  }
  return parse_finite(f, out);
}

// "ddmm.mmmm" / "dddmm.mmmm" with hemisphere → radians.
LineFault parse_nmea_angle(std::string_view value, std::string_view hemi, bool is_lat, int field, double& out) {
  const std::string_view name = is_lat ? "latitude" : "longitude";
  const std::string_view hname = is_lat ? "N/S indicator" : "E/W indicator";
  double v = 0;
  if (value.empty()) return {ParseError::MissingField, field, name};
  if (!parse_finite(value, v)) return {ParseError::BadNumber, field, name};
  if (!(v >= 0.0)) return {ParseError::OutOfRange, field, name};
  const double deg = std::floor(v / 100.0);
  const double min = v - deg * 100.0;
  if (!(min < 60.0)) return {ParseError::OutOfRange, field, name};
  double d = deg + min / 60.0;
  if (d > (is_lat ? 90.0 : 180.0)) return {ParseError::OutOfRange, field, name};
  if (hemi.size() != 1) return {hemi.empty() ? ParseError::MissingField : ParseError::OutOfRange, field + 1, hname};
  const char h = hemi[0];
  if (is_lat ? (h == 'S') : (h == 'W')) d = -d;
  else if (h != (is_lat ? 'N' : 'E')) return {ParseError::OutOfRange, field + 1, hname};
  out = core::deg_to_rad(d);
  return {};
}

// Angle in degrees within [0, 360] → radians in [0, 2π).
bool heading_deg_to_rad(double deg, double& out) {
  if (!(deg >= 0.0 && deg <= 360.0)) return false;
  out = deg == 360.0 ? 0.0 : core::deg_to_rad(deg);
  return true;
}

LineFault parse_tod(std::string_view f, std::int64_t& tod) {
  if (f.empty()) return {ParseError::MissingField, 1, "UTC time"};
  if (!parse_time_of_day(f, tod)) return {ParseError::BadNumber, 1, "UTC time"};
  return {};
}

char mode_letter(std::string_view f) { return f.size() == 1 ? f[0] : '\0'; }

template <class T, class F>
Parsed<T> with_checked_line(std::string_view line, F&& parse_body) {
  const Checked c = check_nmea(line);
  if (c.error != ParseError::None) return fail<T>(c.error);
  return parse_body(c.body);
}

void append_fixed(std::string& out, double v, int decimals) {
  char buf[64];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  if (ec == std::errc()) out.append(buf, p);
}

}  // namespace

NmeaSentence nmea_sentence_type(std::string_view body) {
  const std::string_view addr = body.substr(0, body.find(','));
  if (addr == "GTIMU") return NmeaSentence::Gtimu;
  if (addr.size() != 5) return NmeaSentence::Other;
  const std::string_view f = addr.substr(2);
  if (f == "GGA") return NmeaSentence::Gga;
  if (f == "RMC") return NmeaSentence::Rmc;
  if (f == "VTG") return NmeaSentence::Vtg;
  if (f == "HDT") return NmeaSentence::Hdt;
  if (f == "GST") return NmeaSentence::Gst;
  if (f == "ZDA") return NmeaSentence::Zda;
  if (f == "FPD") return NmeaSentence::Gpfpd;
  return NmeaSentence::Other;
}

core::NavSolution solution_from_gga_quality(int q) {
  using S = core::NavSolution;
  switch (q) {
    case 0: return S::None;
    case 1: return S::Single;
    case 2: return S::Dgnss;
    case 3: return S::Single;
    case 4: return S::RtkFixed;
    case 5: return S::RtkFloat;
    case 6: return S::InertialOnly;
    case 9: return S::Dgnss;
    default: return S::Unknown;
  }
}

core::NavSolution solution_from_nmea_mode(char m) {
  using S = core::NavSolution;
  switch (m) {
    case 'A': return S::Single;
    case 'P': return S::Single;
    case 'D': return S::Dgnss;
    case 'E': return S::InertialOnly;
    case 'F': return S::RtkFloat;
    case 'R': return S::RtkFixed;
    case 'N': return S::None;
    default: return S::Unknown;
  }
}

Parsed<NmeaGga> parse_gga_body(std::string_view body) {
  Body<14> b;
  if (!split_body(body, b)) return fail<NmeaGga>(ParseError::FieldCount);
  if (nmea_sentence_type(body) != NmeaSentence::Gga) return fail<NmeaGga>(ParseError::WrongSentence);
  if (b.size() != 14) return fail<NmeaGga>(ParseError::FieldCount);
  NmeaGga g;
  if (auto f = parse_tod(b[0], g.utc_ns_of_day)) return {std::nullopt, f};
  long q = 0;
  if (b[5].empty()) return fail<NmeaGga>(ParseError::MissingField, 6, "fix quality");
  if (!parse_long(b[5], q)) return fail<NmeaGga>(ParseError::BadNumber, 6, "fix quality");
  if (q < 0 || q > 9) return fail<NmeaGga>(ParseError::OutOfRange, 6, "fix quality");
  g.quality = static_cast<int>(q);
  // Without a fix the position fields are empty: that is not an error.
  const bool no_position = q == 0 && b[1].empty() && b[3].empty();
  if (!no_position) {
    if (auto f = parse_nmea_angle(b[1], b[2], true, 2, g.lat_rad)) return {std::nullopt, f};
    if (auto f = parse_nmea_angle(b[3], b[4], false, 4, g.lon_rad)) return {std::nullopt, f};
  }
  if (!b[6].empty()) {
    long n = 0;
    if (!parse_long(b[6], n)) return fail<NmeaGga>(ParseError::BadNumber, 7, "satellites");
    if (n < 0 || n > 999) return fail<NmeaGga>(ParseError::OutOfRange, 7, "satellites");
    g.satellites = static_cast<int>(n);
  }
  if (!opt_number(b[7], g.hdop)) return fail<NmeaGga>(ParseError::BadNumber, 8, "HDOP");
  if (!opt_number(b[8], g.altitude_msl_m)) return fail<NmeaGga>(ParseError::BadNumber, 9, "altitude");
  if (!(std::isnan(g.altitude_msl_m) || std::fabs(g.altitude_msl_m) < 1e7)) return fail<NmeaGga>(ParseError::OutOfRange, 9, "altitude");
  if (!opt_number(b[10], g.geoid_separation_m)) return fail<NmeaGga>(ParseError::BadNumber, 11, "geoid separation");
  if (!(std::isnan(g.geoid_separation_m) || std::fabs(g.geoid_separation_m) < 1000.0))
    return fail<NmeaGga>(ParseError::OutOfRange, 11, "geoid separation");
  if (!opt_number(b[12], g.dgps_age_s)) return fail<NmeaGga>(ParseError::BadNumber, 13, "age of differential data");
  return {g, {}};
}

Parsed<NmeaRmc> parse_rmc_body(std::string_view body) {
  Body<13> b;
  if (!split_body(body, b)) return fail<NmeaRmc>(ParseError::FieldCount);
  if (nmea_sentence_type(body) != NmeaSentence::Rmc) return fail<NmeaRmc>(ParseError::WrongSentence);
  if (b.size() < 11) return fail<NmeaRmc>(ParseError::FieldCount);
  NmeaRmc r;
  if (auto f = parse_tod(b[0], r.utc_ns_of_day)) return {std::nullopt, f};
  if (b[1] == "A") r.valid = true;
  else if (b[1] == "V") r.valid = false;
  else return fail<NmeaRmc>(b[1].empty() ? ParseError::MissingField : ParseError::OutOfRange, 2, "status");
  if (!(r.valid == false && b[2].empty() && b[4].empty())) {
    if (auto f = parse_nmea_angle(b[2], b[3], true, 3, r.lat_rad)) return {std::nullopt, f};
    if (auto f = parse_nmea_angle(b[4], b[5], false, 5, r.lon_rad)) return {std::nullopt, f};
  }
  double knots = 0, course = 0;
  if (!opt_number(b[6], knots)) return fail<NmeaRmc>(ParseError::BadNumber, 7, "speed over ground");
  if (!(std::isnan(knots) || (knots >= 0 && knots < 1e6))) return fail<NmeaRmc>(ParseError::OutOfRange, 7, "speed over ground");
  r.speed_mps = knots * kKnot_mps;
  if (!opt_number(b[7], course)) return fail<NmeaRmc>(ParseError::BadNumber, 8, "course over ground");
  if (!std::isnan(course) && !heading_deg_to_rad(course, r.course_rad)) return fail<NmeaRmc>(ParseError::OutOfRange, 8, "course over ground");
  if (!b[8].empty()) {
    UtcDate d;
    if (!parse_ddmmyy(b[8], d)) return fail<NmeaRmc>(ParseError::BadNumber, 9, "date");
    r.date = d;
  }
  if (b.size() >= 12) r.mode = mode_letter(b[11]);
  return {r, {}};
}

Parsed<NmeaVtg> parse_vtg_body(std::string_view body) {
  Body<9> b;
  if (!split_body(body, b)) return fail<NmeaVtg>(ParseError::FieldCount);
  if (nmea_sentence_type(body) != NmeaSentence::Vtg) return fail<NmeaVtg>(ParseError::WrongSentence);
  if (b.size() != 8 && b.size() != 9) return fail<NmeaVtg>(ParseError::FieldCount);
  if ((!b[1].empty() && b[1] != "T") || (!b[3].empty() && b[3] != "M") || (!b[5].empty() && b[5] != "N") ||
      (!b[7].empty() && b[7] != "K"))
    return fail<NmeaVtg>(ParseError::WrongSentence, 0, "unit letters (pre-NMEA-2.3 VTG layout?)");
  NmeaVtg v;
  double course = 0, knots = 0, kmh = 0;
  if (!opt_number(b[0], course)) return fail<NmeaVtg>(ParseError::BadNumber, 1, "course over ground");
  if (!std::isnan(course) && !heading_deg_to_rad(course, v.course_rad)) return fail<NmeaVtg>(ParseError::OutOfRange, 1, "course over ground");
  if (!opt_number(b[4], knots)) return fail<NmeaVtg>(ParseError::BadNumber, 5, "speed (knots)");
  if (!opt_number(b[6], kmh)) return fail<NmeaVtg>(ParseError::BadNumber, 7, "speed (km/h)");
  v.speed_mps = !std::isnan(knots) ? knots * kKnot_mps : kmh / 3.6;
  if (!(std::isnan(v.speed_mps) || (v.speed_mps >= 0 && v.speed_mps < 1e6))) return fail<NmeaVtg>(ParseError::OutOfRange, 5, "speed");
  if (b.size() == 9) v.mode = mode_letter(b[8]);
  return {v, {}};
}

Parsed<NmeaHdt> parse_hdt_body(std::string_view body) {
  Body<2> b;
  if (!split_body(body, b)) return fail<NmeaHdt>(ParseError::FieldCount);
  if (nmea_sentence_type(body) != NmeaSentence::Hdt) return fail<NmeaHdt>(ParseError::WrongSentence);
  if (b.size() != 2) return fail<NmeaHdt>(ParseError::FieldCount);
  double deg = 0;
  if (b[0].empty()) return fail<NmeaHdt>(ParseError::MissingField, 1, "heading");
  if (!parse_finite(b[0], deg)) return fail<NmeaHdt>(ParseError::BadNumber, 1, "heading");
  NmeaHdt h;
  if (!heading_deg_to_rad(deg, h.heading_rad)) return fail<NmeaHdt>(ParseError::OutOfRange, 1, "heading");
  if (b[1] != "T") return fail<NmeaHdt>(ParseError::OutOfRange, 2, "true indicator");
  return {h, {}};
}

Parsed<NmeaGst> parse_gst_body(std::string_view body) {
  Body<8> b;
  if (!split_body(body, b)) return fail<NmeaGst>(ParseError::FieldCount);
  if (nmea_sentence_type(body) != NmeaSentence::Gst) return fail<NmeaGst>(ParseError::WrongSentence);
  if (b.size() != 8) return fail<NmeaGst>(ParseError::FieldCount);
  NmeaGst g;
  if (auto f = parse_tod(b[0], g.utc_ns_of_day)) return {std::nullopt, f};
  static constexpr std::string_view kNames[] = {"RMS",       "semi-major σ", "semi-minor σ", "orientation",
                                                "latitude σ", "longitude σ",  "altitude σ"};
  double* const out[] = {&g.rms_m, &g.semi_major_m, &g.semi_minor_m, &g.orientation_rad, &g.lat_sigma_m, &g.lon_sigma_m, &g.alt_sigma_m};
  for (std::size_t i = 0; i < 7; ++i) {
    if (!opt_number(b[i + 1], *out[i])) return fail<NmeaGst>(ParseError::BadNumber, static_cast<int>(i) + 2, kNames[i]);
    if (i != 3 && *out[i] < 0) return fail<NmeaGst>(ParseError::OutOfRange, static_cast<int>(i) + 2, kNames[i]);
  }
  if (!std::isnan(g.orientation_rad)) g.orientation_rad = core::deg_to_rad(g.orientation_rad);
  return {g, {}};
}

Parsed<NmeaZda> parse_zda_body(std::string_view body) {
  Body<6> b;
  if (!split_body(body, b)) return fail<NmeaZda>(ParseError::FieldCount);
  if (nmea_sentence_type(body) != NmeaSentence::Zda) return fail<NmeaZda>(ParseError::WrongSentence);
  if (b.size() != 6) return fail<NmeaZda>(ParseError::FieldCount);
  NmeaZda z;
  if (auto f = parse_tod(b[0], z.utc_ns_of_day)) return {std::nullopt, f};
  long v[3] = {0, 0, 0};
  static constexpr std::string_view kNames[] = {"day", "month", "year"};
  for (std::size_t i = 0; i < 3; ++i) {
    if (b[i + 1].empty()) return fail<NmeaZda>(ParseError::MissingField, static_cast<int>(i) + 2, kNames[i]);
    if (!parse_long(b[i + 1], v[i])) return fail<NmeaZda>(ParseError::BadNumber, static_cast<int>(i) + 2, kNames[i]);
  }
  if (v[2] < 1980 || v[2] > 9999) return fail<NmeaZda>(ParseError::OutOfRange, 4, "year");
  z.date = {static_cast<int>(v[2]), static_cast<int>(v[1]), static_cast<int>(v[0])};
  if (!is_valid_date(z.date)) return fail<NmeaZda>(ParseError::OutOfRange, 2, "day/month");
  long zh = 0, zm = 0;
  if (!b[4].empty() && (!parse_long(b[4], zh) || zh < -13 || zh > 13)) return fail<NmeaZda>(ParseError::BadNumber, 5, "zone hours");
  if (!b[5].empty() && (!parse_long(b[5], zm) || zm < 0 || zm > 59)) return fail<NmeaZda>(ParseError::BadNumber, 6, "zone minutes");
  z.zone_hours = static_cast<int>(zh);
  z.zone_minutes = static_cast<int>(zm);
  return {z, {}};
}

Parsed<NmeaGga> parse_gga(std::string_view line) { return with_checked_line<NmeaGga>(line, parse_gga_body); }
Parsed<NmeaRmc> parse_rmc(std::string_view line) { return with_checked_line<NmeaRmc>(line, parse_rmc_body); }
Parsed<NmeaVtg> parse_vtg(std::string_view line) { return with_checked_line<NmeaVtg>(line, parse_vtg_body); }
Parsed<NmeaHdt> parse_hdt(std::string_view line) { return with_checked_line<NmeaHdt>(line, parse_hdt_body); }
Parsed<NmeaGst> parse_gst(std::string_view line) { return with_checked_line<NmeaGst>(line, parse_gst_body); }
Parsed<NmeaZda> parse_zda(std::string_view line) { return with_checked_line<NmeaZda>(line, parse_zda_body); }

// ---------------------------------------------------------------- $GPFPD

GpfpdStatusMap GpfpdStatusMap::defaults() {
  using S = core::NavSolution;
  GpfpdStatusMap m;
  m.by_low_nibble.fill(S::Unknown);
  m.by_low_nibble[0x0] = S::None;
  m.by_low_nibble[0x1] = S::None;
  m.by_low_nibble[0x2] = S::InertialOnly;
  m.by_low_nibble[0x3] = S::Single;
  m.by_low_nibble[0x4] = S::Single;
  m.by_low_nibble[0x5] = S::RtkFixed;
  m.by_low_nibble[0xB] = S::RtkFixed;
  m.by_low_nibble[0xC] = S::None;
  return m;
}

Parsed<Gpfpd> parse_gpfpd_body(std::string_view body, const GpfpdStatusMap& status_map) {
  Body<15> b;
  if (!split_body(body, b)) return fail<Gpfpd>(ParseError::FieldCount);
  if (b.all.f[0] != "GPFPD") return fail<Gpfpd>(ParseError::WrongSentence);
  if (b.size() != 15) return fail<Gpfpd>(ParseError::FieldCount);
  Gpfpd g;
  core::NavEpoch& e = g.epoch;
  long week = 0;
  if (b[0].empty()) return fail<Gpfpd>(ParseError::MissingField, 1, "GPS week");
  if (!parse_long(b[0], week)) return fail<Gpfpd>(ParseError::BadNumber, 1, "GPS week");
  std::int64_t tow_ns = 0;
  if (b[1].empty()) return fail<Gpfpd>(ParseError::MissingField, 2, "GPS seconds of week");
  if (!detail::parse_seconds_ns(b[1], core::kSecondsPerWeek, tow_ns)) {
    double v = 0;
    return fail<Gpfpd>(parse_finite(b[1], v) ? ParseError::OutOfRange : ParseError::BadNumber, 2, "GPS seconds of week");
  }
  const auto t = gps_time_from_week_tow_ns(week, tow_ns);
  if (!t) return fail<Gpfpd>(ParseError::OutOfRange, week < 0 || week > kMaxGpsWeek ? 1 : 2, week < 0 || week > kMaxGpsWeek ? "GPS week" : "GPS seconds of week");
  e.t = *t;

  static constexpr std::string_view kNames[] = {"heading", "pitch", "roll", "latitude", "longitude", "altitude",
                                                "east velocity", "north velocity", "up velocity", "baseline"};
  double v[10];
  for (std::size_t i = 0; i < 10; ++i)
    if (!opt_number(b[i + 2], v[i])) return fail<Gpfpd>(ParseError::BadNumber, static_cast<int>(i) + 3, kNames[i]);
  auto bad = [&](std::size_t i) { return fail<Gpfpd>(ParseError::OutOfRange, static_cast<int>(i) + 3, kNames[i]); };
  if (!std::isnan(v[0]) && !heading_deg_to_rad(v[0], e.heading_rad)) return bad(0);
  if (!(std::isnan(v[1]) || std::fabs(v[1]) <= 90.0)) return bad(1);
  if (!(std::isnan(v[2]) || std::fabs(v[2]) <= 180.0)) return bad(2);
  if (!(std::isnan(v[3]) || std::fabs(v[3]) <= 90.0)) return bad(3);
  if (!(std::isnan(v[4]) || std::fabs(v[4]) <= 180.0)) return bad(4);
  if (!(std::isnan(v[5]) || std::fabs(v[5]) < 1e7)) return bad(5);
  for (std::size_t i = 6; i < 9; ++i)
    if (!(std::isnan(v[i]) || std::fabs(v[i]) < 1e5)) return bad(i);
  if (!(std::isnan(v[9]) || v[9] >= 0.0)) return bad(9);
  e.pitch_rad = core::deg_to_rad(v[1]);
  e.roll_rad = core::deg_to_rad(v[2]);
  e.lat_rad = core::deg_to_rad(v[3]);
  e.lon_rad = core::deg_to_rad(v[4]);
  e.height_m = v[5];
  e.v_enu_mps = {v[6], v[7], v[8]};
  g.baseline_m = v[9];
  long n1 = -1, n2 = -1;
  if (!b[12].empty() && (!parse_long(b[12], n1) || n1 < 0 || n1 > 999)) return fail<Gpfpd>(ParseError::BadNumber, 13, "NSV1");
  if (!b[13].empty() && (!parse_long(b[13], n2) || n2 < 0 || n2 > 999)) return fail<Gpfpd>(ParseError::BadNumber, 14, "NSV2");
  g.nsv1 = static_cast<int>(n1);
  g.nsv2 = static_cast<int>(n2);
  e.satellites = g.nsv1;
  std::uint32_t status = 0;
  if (b[14].empty()) return fail<Gpfpd>(ParseError::MissingField, 15, "status");
  if (b[14].size() > 2 || !detail::parse_hex(b[14], status)) return fail<Gpfpd>(ParseError::BadNumber, 15, "status");
  g.status = static_cast<std::uint8_t>(status);
  e.solution = status_map.by_low_nibble[status & 0x0F];
  return {g, {}};
}

Parsed<Gpfpd> parse_gpfpd(std::string_view line, const GpfpdStatusMap& status_map) {
  return with_checked_line<Gpfpd>(line, [&](std::string_view body) { return parse_gpfpd_body(body, status_map); });
}

std::string format_gpfpd(const core::NavEpoch& e, std::uint8_t status, double baseline_m, int nsv2) {
  const std::int64_t ms = (e.t + 500'000) / 1'000'000;
  constexpr std::int64_t kMsPerWeek = core::kSecondsPerWeek * 1000;
  std::string body;
  body.reserve(160);
  body.append("GPFPD,");
  body.append(std::to_string(ms / kMsPerWeek));
  body.push_back(',');
  append_fixed(body, static_cast<double>(ms % kMsPerWeek) / 1000.0, 3);
  const auto angle = [&](double rad) {
    body.push_back(',');
    if (rad == rad) append_fixed(body, core::rad_to_deg(rad), 3);
  };
  angle(e.heading_rad);
  angle(e.pitch_rad);
  angle(e.roll_rad);
  const auto num = [&](double v, int decimals) {
    body.push_back(',');
    if (v == v) append_fixed(body, v, decimals);
  };
  num(core::rad_to_deg(e.lat_rad), 8);
  num(core::rad_to_deg(e.lon_rad), 8);
  num(e.height_m, 2);
  num(e.v_enu_mps.x(), 3);
  num(e.v_enu_mps.y(), 3);
  num(e.v_enu_mps.z(), 3);
  num(baseline_m, 3);
  body.push_back(',');
  body.append(std::to_string(e.satellites < 0 ? 0 : e.satellites));
  body.push_back(',');
  body.append(std::to_string(nsv2));
  body.push_back(',');
  constexpr char kHex[] = "0123456789ABCDEF";
  body.push_back(kHex[status >> 4]);
  body.push_back(kHex[status & 0x0F]);
  return nmea_frame(body);
}

// ---------------------------------------------------------------- assembly

NmeaEpochAssembler::NmeaEpochAssembler(NmeaEpochOptions options) : opt_(options) {
  if (opt_.date) {
    last_date_ = opt_.date;
    last_tod_ = 0;
  }
}

void NmeaEpochAssembler::open(std::int64_t tod_ns, std::vector<core::NavEpoch>& out) {
  if (open_ && cur_.tod_ns == tod_ns) return;
  if (open_) flush(out);
  cur_ = Group{};
  cur_.tod_ns = tod_ns;
  open_ = true;
  if (stash_used_) {
    // Untimed sentences that arrived after their epoch's slot was taken.
    if (stash_.heading_set) {
      cur_.e.heading_rad = stash_.e.heading_rad;
      cur_.heading_set = true;
    }
    if (stash_.velocity_set) {
      cur_.e.v_enu_mps = stash_.e.v_enu_mps;
      cur_.velocity_set = true;
    }
    if (cur_.e.solution == core::NavSolution::Unknown) cur_.e.solution = stash_.e.solution;
    cur_.has_content = true;
    stash_ = Group{};
    stash_used_ = false;
  }
}

void NmeaEpochAssembler::set_velocity(Group& g, double speed_mps, double course_rad, char mode) {
  if (!g.velocity_set && speed_mps == speed_mps) {
    // A speed of zero has no course: the velocity is still known (zero).
    const double c = course_rad == course_rad ? course_rad : 0.0;
    if (course_rad == course_rad || speed_mps == 0.0) {
      g.e.v_enu_mps = {speed_mps * std::sin(c), speed_mps * std::cos(c), core::NavEpoch::kNaN};
      g.velocity_set = true;
      g.has_content = true;
    }
  }
  if (!g.solution_from_gga && g.e.solution == core::NavSolution::Unknown) g.e.solution = solution_from_nmea_mode(mode);
}

void NmeaEpochAssembler::add(const NmeaGga& s, std::vector<core::NavEpoch>& out) {
  open(s.utc_ns_of_day, out);
  core::NavEpoch& e = cur_.e;
  if (s.quality != 0 && !(e.lat_rad == e.lat_rad)) {
    e.lat_rad = s.lat_rad;
    e.lon_rad = s.lon_rad;
    e.height_m = s.geoid_separation_m == s.geoid_separation_m ? s.altitude_msl_m + s.geoid_separation_m : s.altitude_msl_m;
  } else if (s.quality != 0 && !(e.height_m == e.height_m)) {
    e.height_m = s.geoid_separation_m == s.geoid_separation_m ? s.altitude_msl_m + s.geoid_separation_m : s.altitude_msl_m;
  }
  if (!cur_.solution_from_gga) {
    e.solution = solution_from_gga_quality(s.quality);
    cur_.solution_from_gga = true;
  }
  if (e.satellites < 0) e.satellites = s.satellites;
  cur_.has_content = true;
}

void NmeaEpochAssembler::add(const NmeaRmc& s, std::vector<core::NavEpoch>& out) {
  open(s.utc_ns_of_day, out);
  if (s.date && !cur_.date) cur_.date = s.date;
  core::NavEpoch& e = cur_.e;
  if (!s.valid) {
    if (!cur_.solution_from_gga && e.solution == core::NavSolution::Unknown) e.solution = core::NavSolution::None;
    cur_.has_content = true;
    return;
  }
  if (!(e.lat_rad == e.lat_rad) && s.lat_rad == s.lat_rad) {
    e.lat_rad = s.lat_rad;
    e.lon_rad = s.lon_rad;
  }
  set_velocity(cur_, s.speed_mps, s.course_rad, s.mode);
  cur_.has_content = true;
}

void NmeaEpochAssembler::add(const NmeaZda& s, std::vector<core::NavEpoch>& out) {
  open(s.utc_ns_of_day, out);
  if (!cur_.date) cur_.date = s.date;
}

void NmeaEpochAssembler::add(const NmeaGst& s, std::vector<core::NavEpoch>& out) { open(s.utc_ns_of_day, out); }

void NmeaEpochAssembler::add(const NmeaVtg& s) {
  if (!open_) {
    ++untimed_dropped_;
    return;
  }
  Group& g = cur_.velocity_set ? stash_ : cur_;
  if (&g == &stash_) {
    if (stash_.velocity_set) {
      ++untimed_dropped_;
      return;
    }
    stash_used_ = true;
  }
  set_velocity(g, s.speed_mps, s.course_rad, s.mode);
}

void NmeaEpochAssembler::add(const NmeaHdt& s) {
  if (!open_) {
    ++untimed_dropped_;
    return;
  }
  Group& g = cur_.heading_set ? stash_ : cur_;
  if (&g == &stash_) {
    if (stash_.heading_set) {
      ++untimed_dropped_;
      return;
    }
    stash_used_ = true;
  }
  g.e.heading_rad = s.heading_rad;
  g.heading_set = true;
  g.has_content = true;
}

void NmeaEpochAssembler::emit(Group& g, const UtcDate& date, std::vector<core::NavEpoch>& out) {
  if (!g.has_content) return;
  const auto t = gps_time_from_utc(date, g.tod_ns, opt_.leap_seconds);
  if (!t) {
    ++undated_dropped_;
    return;
  }
  g.e.t = *t;
  out.push_back(g.e);
}

void NmeaEpochAssembler::flush(std::vector<core::NavEpoch>& out) {
  if (!open_) return;
  open_ = false;
  Group& g = cur_;
  UtcDate date;
  if (g.date) {
    date = *g.date;
    // Back-date the epochs that waited for a date, newest first.
    UtcDate d = date;
    std::int64_t tod = g.tod_ns;
    for (auto it = undated_.rbegin(); it != undated_.rend(); ++it) {
      if (it->tod_ns > tod + kTwelveHoursNs) d = add_days(d, -1);
      tod = it->tod_ns;
      it->date = d;
    }
    for (auto& u : undated_) emit(u, *u.date, out);
    undated_.clear();
  } else if (last_date_) {
    date = *last_date_;
    if (g.tod_ns + kTwelveHoursNs < last_tod_) date = add_days(date, 1);
  } else {
    if (!g.has_content) return;
    if (undated_.size() >= opt_.max_undated_epochs) {
      ++undated_dropped_;
      undated_.pop_front();
    }
    undated_.push_back(g);
    return;
  }
  last_date_ = date;
  last_tod_ = g.tod_ns;
  emit(g, date, out);
}

void NmeaEpochAssembler::finish(std::vector<core::NavEpoch>& out) {
  flush(out);
  undated_dropped_ += undated_.size();
  undated_.clear();
}

}  // namespace navcal::drivers::formats
