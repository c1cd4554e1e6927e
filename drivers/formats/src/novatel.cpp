#include "navcal/drivers/formats/novatel.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <string>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/time_tags.hpp"
#include "text_fields.hpp"

namespace navcal::drivers::formats {
namespace {

using detail::parse_finite;
using detail::parse_long;

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

template <class T>
Parsed<T> fail(ParseError e, int field = 0, std::string_view name = {}) {
  return {std::nullopt, {e, field, name}};
}

LineFault parse_week_seconds(std::string_view wf, std::string_view sf, int field, long& week, std::int64_t& tow_ns) {
  if (wf.empty()) return {ParseError::MissingField, field, "GPS week"};
  if (!parse_long(wf, week)) return {ParseError::BadNumber, field, "GPS week"};
  if (week < 0 || week > kMaxGpsWeek) return {ParseError::OutOfRange, field, "GPS week"};
  if (sf.empty()) return {ParseError::MissingField, field + 1, "GPS seconds of week"};
  if (!detail::parse_seconds_ns(sf, core::kSecondsPerWeek, tow_ns)) {
    double v = 0;
    return {parse_finite(sf, v) ? ParseError::OutOfRange : ParseError::BadNumber, field + 1, "GPS seconds of week"};
  }
  if (!gps_time_from_week_tow_ns(week, tow_ns)) return {ParseError::OutOfRange, field + 1, "GPS seconds of week"};
  return {};
}

// Numbers of the data fields [first, first + n) into v (all required).
template <std::size_t N>
LineFault numbers(const detail::Fields<N>& f, std::size_t first, std::size_t n, double* v,
                  const std::string_view* names) {
  for (std::size_t i = 0; i < n; ++i) {
    const std::string_view s = f[first + i];
    const int field = static_cast<int>(first + i) + 1;
    if (s.empty()) return {ParseError::MissingField, field, names[i]};
    if (!parse_finite(s, v[i])) return {ParseError::BadNumber, field, names[i]};
  }
  return {};
}

LineFault check_attitude_position(double lat, double lon, double roll, double pitch, double azi, int lat_field,
                                  int att_field) {
  if (std::fabs(lat) > 90.0) return {ParseError::OutOfRange, lat_field, "latitude"};
  if (std::fabs(lon) > 180.0) return {ParseError::OutOfRange, lat_field + 1, "longitude"};
  if (std::fabs(roll) > 180.0) return {ParseError::OutOfRange, att_field, "roll"};
  if (std::fabs(pitch) > 90.0) return {ParseError::OutOfRange, att_field + 1, "pitch"};
  if (!(azi >= 0.0 && azi <= 360.0)) return {ParseError::OutOfRange, att_field + 2, "azimuth"};
  return {};
}

double heading_rad(double azi_deg) { return azi_deg == 360.0 ? 0.0 : core::deg_to_rad(azi_deg); }

bool starts_with(std::string_view s, std::string_view p) { return s.substr(0, p.size()) == p; }

}  // namespace

std::uint32_t crc32_novatel(std::string_view data) {
  std::uint32_t crc = 0;
  for (const char c : data) crc = kCrcTable[(crc ^ static_cast<std::uint8_t>(c)) & 0xFFu] ^ (crc >> 8);
  return crc;
}

std::string novatel_frame(std::string_view body) {
  static constexpr char kHex[] = "0123456789abcdef";
  const std::uint32_t crc = crc32_novatel(body);
  std::string out;
  out.reserve(body.size() + 12);
  out.push_back('#');
  out.append(body);
  out.push_back('*');
  for (int shift = 28; shift >= 0; shift -= 4) out.push_back(kHex[(crc >> shift) & 0xFu]);
  out.append("\r\n");
  return out;
}

Parsed<NovatelLog> check_novatel(std::string_view line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  if (line.empty() || line.front() != '#') return fail<NovatelLog>(ParseError::NoStart);
  const auto star = line.rfind('*');
  if (star == std::string_view::npos || line.size() - star != 9) return fail<NovatelLog>(ParseError::NoChecksum);
  std::uint32_t expected = 0;
  if (!detail::parse_hex(line.substr(star + 1), expected)) return fail<NovatelLog>(ParseError::NoChecksum);
  const std::string_view body = line.substr(1, star - 1);
  if (crc32_novatel(body) != expected) return fail<NovatelLog>(ParseError::BadChecksum);
  const auto semi = body.find(';');
  if (semi == std::string_view::npos) return fail<NovatelLog>(ParseError::FieldCount, 0, "';' after the header");
  NovatelLog log;
  const std::string_view head = body.substr(0, semi);
  log.data = body.substr(semi + 1);
  detail::Fields<10> h;
  detail::split(head, ',', h);
  if (h.count != 10) return fail<NovatelLog>(ParseError::FieldCount, 0, "header");
  log.name = h[0];
  log.header = head.substr(std::min(head.size(), h[0].size() + 1));
  log.time_status = h[4];
  if (auto f = parse_week_seconds(h[5], h[6], 5, log.week, log.tow_ns)) {
    f.field_name = f.field == 5 ? "header GPS week" : "header GPS seconds";
    return {std::nullopt, f};
  }
  return {log, {}};
}

core::NavSolution solution_from_ins_status(std::string_view s) {
  using S = core::NavSolution;
  if (s == "INS_SOLUTION_GOOD" || s == "INS_HIGH_VARIANCE" || s == "INS_ALIGNMENT_COMPLETE") return S::Unknown;
  if (s == "INS_SOLUTION_FREE") return S::InertialOnly;
  if (s == "INS_INACTIVE" || s == "INS_ALIGNING" || s == "DETERMINING_ORIENTATION" || s == "WAITING_INITIALPOS" ||
      s == "WAITING_AZIMUTH" || s == "INITIALIZING_BIASES" || s == "MOTION_DETECT" || s == "WAITING_ALIGNMENTORIENTATION")
    return S::None;
  return S::Unknown;
}

core::NavSolution solution_from_position_type(std::string_view p) {
  using S = core::NavSolution;
  if (p == "NONE") return S::None;
  if (p == "INS" || p == "PROPAGATED") return S::InertialOnly;
  if (p == "INS_PSRSP" || p == "SINGLE") return S::Single;
  if (p == "INS_PSRDIFF" || p == "INS_SBAS" || p == "PSRDIFF" || p == "WAAS") return S::Dgnss;
  if (p == "INS_RTKFLOAT" || p == "FLOATL1" || p == "NARROW_FLOAT" || p == "WIDE_FLOAT") return S::RtkFloat;
  if (p == "INS_RTKFIXED" || p == "NARROW_INT" || p == "WIDE_INT" || p == "L1_INT") return S::RtkFixed;
  if (starts_with(p, "INS_PPP") || starts_with(p, "PPP")) return S::Single;
  return S::Unknown;
}

Parsed<core::NavEpoch> parse_inspva(const NovatelLog& log) {
  if (log.name != "INSPVAA") return fail<core::NavEpoch>(ParseError::WrongSentence);
  detail::Fields<12> f;
  detail::split(log.data, ',', f);
  if (f.count != 12) return fail<core::NavEpoch>(ParseError::FieldCount);
  long week = 0;
  std::int64_t tow_ns = 0;
  if (auto e = parse_week_seconds(f[0], f[1], 1, week, tow_ns)) return {std::nullopt, e};
  static constexpr std::string_view kNames[] = {"latitude", "longitude", "height", "north velocity", "east velocity",
                                                "up velocity", "roll", "pitch", "azimuth"};
  double v[9];
  if (auto e = numbers(f, 2, 9, v, kNames)) return {std::nullopt, e};
  if (auto e = check_attitude_position(v[0], v[1], v[6], v[7], v[8], 3, 9)) return {std::nullopt, e};
  core::NavEpoch ep;
  ep.t = *gps_time_from_week_tow_ns(week, tow_ns);
  ep.lat_rad = core::deg_to_rad(v[0]);
  ep.lon_rad = core::deg_to_rad(v[1]);
  ep.height_m = v[2];
  ep.v_enu_mps = {v[4], v[3], v[5]};
  ep.roll_rad = core::deg_to_rad(v[6]);
  ep.pitch_rad = core::deg_to_rad(v[7]);
  ep.heading_rad = heading_rad(v[8]);
  ep.solution = solution_from_ins_status(f[11]);
  return {ep, {}};
}

Parsed<core::NavEpoch> parse_inspvax(const NovatelLog& log) {
  if (log.name != "INSPVAXA") return fail<core::NavEpoch>(ParseError::WrongSentence);
  detail::Fields<23> f;
  detail::split(log.data, ',', f);
  if (f.count != 23) return fail<core::NavEpoch>(ParseError::FieldCount);
  static constexpr std::string_view kNames[] = {"latitude",      "longitude",   "height (MSL)", "undulation",
                                                "north velocity", "east velocity", "up velocity", "roll",
                                                "pitch",          "azimuth"};
  double v[10];
  if (auto e = numbers(f, 2, 10, v, kNames)) return {std::nullopt, e};
  if (auto e = check_attitude_position(v[0], v[1], v[7], v[8], v[9], 3, 10)) return {std::nullopt, e};
  // MSL height + undulation, both finite, may still overflow (±1.8e308 each).
  if (!std::isfinite(v[2] + v[3])) return fail<core::NavEpoch>(ParseError::OutOfRange, 5, kNames[2]);
  core::NavEpoch ep;
  ep.t = *gps_time_from_week_tow_ns(log.week, log.tow_ns);
  ep.lat_rad = core::deg_to_rad(v[0]);
  ep.lon_rad = core::deg_to_rad(v[1]);
  ep.height_m = v[2] + v[3];
  ep.v_enu_mps = {v[5], v[4], v[6]};
  ep.roll_rad = core::deg_to_rad(v[7]);
  ep.pitch_rad = core::deg_to_rad(v[8]);
  ep.heading_rad = heading_rad(v[9]);
  const core::NavSolution ins = solution_from_ins_status(f[0]);
  ep.solution = ins == core::NavSolution::None ? ins : solution_from_position_type(f[1]);
  if (ep.solution == core::NavSolution::Unknown) ep.solution = ins;
  return {ep, {}};
}

Parsed<core::ImuSample> parse_rawimu(const NovatelLog& log, const NovatelImuScale& scale) {
  if (log.name != "RAWIMUA") return fail<core::ImuSample>(ParseError::WrongSentence);
  detail::Fields<9> f;
  detail::split(log.data, ',', f);
  if (f.count != 9) return fail<core::ImuSample>(ParseError::FieldCount);
  long week = 0;
  std::int64_t tow_ns = 0;
  if (auto e = parse_week_seconds(f[0], f[1], 1, week, tow_ns)) return {std::nullopt, e};
  std::uint32_t status = 0;
  if (!detail::parse_hex(f[2], status)) return fail<core::ImuSample>(ParseError::BadNumber, 3, "IMU status");
  static constexpr std::string_view kNames[] = {"z accel", "-y accel", "x accel", "z gyro", "-y gyro", "x gyro"};
  long c[6];
  for (std::size_t i = 0; i < 6; ++i) {
    if (f[3 + i].empty()) return fail<core::ImuSample>(ParseError::MissingField, static_cast<int>(i) + 4, kNames[i]);
    if (!parse_long(f[3 + i], c[i])) return fail<core::ImuSample>(ParseError::BadNumber, static_cast<int>(i) + 4, kNames[i]);
  }
  if (!(scale.gyro_rad_per_lsb > 0 && scale.accel_mps_per_lsb > 0 && scale.data_rate_hz > 0))
    return fail<core::ImuSample>(ParseError::Unsupported, 0, "RAWIMU needs the IMU's gyro/accel scale factors and data rate");
  core::ImuSample s;
  s.device_time_ns = *gps_time_from_week_tow_ns(week, tow_ns);
  const double ka = scale.accel_mps_per_lsb * scale.data_rate_hz, kg = scale.gyro_rad_per_lsb * scale.data_rate_hz;
  s.accel_mps2 = {static_cast<double>(c[2]) * ka, -static_cast<double>(c[1]) * ka, static_cast<double>(c[0]) * ka};
  s.gyro_radps = {static_cast<double>(c[5]) * kg, -static_cast<double>(c[4]) * kg, static_cast<double>(c[3]) * kg};
  s.temperature_c = core::NavEpoch::kNaN;
  return {s, {}};
}

Parsed<core::ImuSample> parse_corrimudata(const NovatelLog& log, const NovatelImuScale& scale) {
  if (log.name != "CORRIMUDATAA") return fail<core::ImuSample>(ParseError::WrongSentence);
  detail::Fields<8> f;
  detail::split(log.data, ',', f);
  if (f.count != 8) return fail<core::ImuSample>(ParseError::FieldCount);
  long week = 0;
  std::int64_t tow_ns = 0;
  if (auto e = parse_week_seconds(f[0], f[1], 1, week, tow_ns)) return {std::nullopt, e};
  static constexpr std::string_view kNames[] = {"pitch rate", "roll rate", "yaw rate", "lateral acceleration",
                                                "longitudinal acceleration", "vertical acceleration"};
  double v[6];
  if (auto e = numbers(f, 2, 6, v, kNames)) return {std::nullopt, e};
  double k = 1.0;
  if (scale.corrimu_per_sample) {
    if (!(scale.data_rate_hz > 0))
      return fail<core::ImuSample>(ParseError::Unsupported, 0, "CORRIMUDATA per-sample increments need the IMU data rate");
    k = scale.data_rate_hz;
  }
  // Increments per sample times the rate may overflow.
  for (std::size_t i = 0; i < 6; ++i)
    if (!std::isfinite(v[i] * k)) return fail<core::ImuSample>(ParseError::OutOfRange, static_cast<int>(i) + 3, kNames[i]);
  core::ImuSample s;
  s.device_time_ns = *gps_time_from_week_tow_ns(week, tow_ns);
  s.gyro_radps = {v[0] * k, v[1] * k, v[2] * k};
  s.accel_mps2 = {v[3] * k, v[4] * k, v[5] * k};
  s.temperature_c = core::NavEpoch::kNaN;
  return {s, {}};
}

// ---------------------------------------------------------------- output

std::string_view ins_status_for(core::NavSolution s) {
  return s == core::NavSolution::None ? "INS_ALIGNING" : "INS_SOLUTION_GOOD";
}

std::string_view position_type_for(core::NavSolution s) {
  using S = core::NavSolution;
  switch (s) {
    case S::None: return "NONE";
    case S::InertialOnly: return "INS";
    case S::Dgnss: return "INS_PSRDIFF";
    case S::RtkFloat: return "INS_RTKFLOAT";
    case S::RtkFixed: return "INS_RTKFIXED";
    case S::Single:
    case S::Unknown: break;
  }
  return "INS_PSRSP";
}

namespace {

// Fixed-point text; NaN (a field the epoch lacks) as 0, "-0.000" as "0.000".
void put_fixed(std::string& out, double v, int decimals) {
  if (!std::isfinite(v)) v = 0.0;
  char buf[64];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  std::string_view s(buf, ec == std::errc() ? static_cast<std::size_t>(p - buf) : 0);
  if (!s.empty() && s.front() == '-' && s.find_first_not_of("-0.") == std::string_view::npos) s.remove_prefix(1);
  out.append(s);
  out.push_back(',');
}

}  // namespace

std::string format_inspvaxa(const core::NavEpoch& e, const InspvaxExtra& x) {
  const std::int64_t t_ms = (std::max<std::int64_t>(e.t, 0) + 500'000) / 1'000'000;
  constexpr std::int64_t kMsPerWeek = core::kSecondsPerWeek * 1000;
  std::string body;
  body.reserve(320);
  body.append("INSPVAXA,COM1,0,0.0,");
  body.append(x.time_status);
  body.push_back(',');
  body.append(std::to_string(t_ms / kMsPerWeek));
  body.push_back(',');
  put_fixed(body, static_cast<double>(t_ms % kMsPerWeek) / 1000.0, 3);
  body.append("00000000,0000,0;");
  body.append(x.ins_status);
  body.push_back(',');
  body.append(x.pos_type);
  body.push_back(',');
  put_fixed(body, core::rad_to_deg(e.lat_rad), 11);
  put_fixed(body, core::rad_to_deg(e.lon_rad), 11);
  put_fixed(body, e.height_m - x.undulation_m, 4);
  put_fixed(body, x.undulation_m, 4);
  put_fixed(body, e.v_enu_mps.y(), 4);
  put_fixed(body, e.v_enu_mps.x(), 4);
  put_fixed(body, e.v_enu_mps.z(), 4);
  put_fixed(body, core::rad_to_deg(e.roll_rad), 9);
  put_fixed(body, core::rad_to_deg(e.pitch_rad), 9);
  put_fixed(body, std::isfinite(e.heading_rad) ? core::rad_to_deg(e.heading_rad) : 0.0, 9);
  put_fixed(body, x.sigma_position_enu_m.y(), 4);  // latitude σ: north
  put_fixed(body, x.sigma_position_enu_m.x(), 4);  // longitude σ: east
  put_fixed(body, x.sigma_position_enu_m.z(), 4);
  put_fixed(body, x.sigma_velocity_enu_mps.y(), 4);
  put_fixed(body, x.sigma_velocity_enu_mps.x(), 4);
  put_fixed(body, x.sigma_velocity_enu_mps.z(), 4);
  put_fixed(body, core::rad_to_deg(x.sigma_roll_rad), 4);
  put_fixed(body, core::rad_to_deg(x.sigma_pitch_rad), 4);
  put_fixed(body, core::rad_to_deg(x.sigma_azimuth_rad), 4);
  body.append("0,0");
  return novatel_frame(body);
}

}  // namespace navcal::drivers::formats
