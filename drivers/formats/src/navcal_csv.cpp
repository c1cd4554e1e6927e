#include "navcal/drivers/formats/navcal_csv.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/time_tags.hpp"
#include "text_fields.hpp"

namespace navcal::drivers::formats {
namespace {

using detail::trim;
using C = NavcalCsvParser::Column;

constexpr std::string_view kNames[] = {"gps_week",   "gps_tow_s",  "lat_deg",    "lon_deg",      "height_m",
                                       "ve_mps",     "vn_mps",     "vu_mps",     "heading_deg",  "pitch_deg",
                                       "roll_deg",   "gyro_x_dps", "gyro_y_dps", "gyro_z_dps",   "accel_x_mps2",
                                       "accel_y_mps2", "accel_z_mps2", "temperature_c", "solution"};
static_assert(std::size(kNames) == NavcalCsvParser::kColumnCount);

std::string_view strip_line(std::string_view line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  if (line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
  return line;
}

C column_of(std::string_view name) {
  for (std::size_t i = 0; i < std::size(kNames); ++i)
    if (name == kNames[i]) return static_cast<C>(i);
  return C::kSkip;
}

void append_fixed(std::string& out, double v, int decimals) {
  if (!(v == v)) return;  // NaN: empty cell
  char buf[64];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  if (ec != std::errc()) return;
  std::string_view s(buf, static_cast<std::size_t>(p - buf));
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string_view::npos) s.remove_prefix(1);
  out.append(s);
}

/// The nine cells after the time tag of a navigation row, in the writer's
/// units (degrees at the edge) and their fixed decimals; the heading in [0, 360).
constexpr int kNavDecimals[9] = {10, 10, 4, 4, 4, 4, 7, 7, 7};

std::array<double, 9> nav_cells(const core::NavEpoch& e) {
  double h = core::rad_to_deg(e.heading_rad);
  if (h == h) {
    h = std::fmod(h, 360.0);
    if (h < 0) h += 360.0;
    if (h >= 359.99999995) h = 0.0;  // would print as 360.0000000
  }
  return {core::rad_to_deg(e.lat_rad), core::rad_to_deg(e.lon_rad), e.height_m,
          e.v_enu_mps.x(),             e.v_enu_mps.y(),             e.v_enu_mps.z(),
          h,                           core::rad_to_deg(e.pitch_rad), core::rad_to_deg(e.roll_rad)};
}

/// A navigation row's values (degrees, as read) into `e` (radians); the first
/// column whose value is out of range, or kColumnCount when every one is in range.
C nav_epoch_of(core::GpsTimeNs t, const std::array<double, NavcalCsvParser::kColumnCount>& v, core::NavSolution solution,
               core::NavEpoch& e) {
  static constexpr std::pair<C, double> kLimits[] = {
      {C::kLat, 90.0}, {C::kLon, 180.0}, {C::kPitch, 90.0}, {C::kRoll, 180.0}, {C::kHeading, 360.0}};
  for (const auto& [c, limit] : kLimits)
    if (std::fabs(v[c]) > limit) return c;
  e.t = t;
  e.lat_rad = core::deg_to_rad(v[C::kLat]);
  e.lon_rad = core::deg_to_rad(v[C::kLon]);
  e.height_m = v[C::kHeight];
  e.v_enu_mps = {v[C::kVe], v[C::kVn], v[C::kVu]};
  if (v[C::kHeading] == v[C::kHeading]) {
    double h = std::fmod(v[C::kHeading], 360.0);
    if (h < 0) h += 360.0;
    if (h >= 360.0) h = 0.0;
    e.heading_rad = core::deg_to_rad(h);
  }
  e.pitch_rad = core::deg_to_rad(v[C::kPitch]);
  e.roll_rad = core::deg_to_rad(v[C::kRoll]);
  e.solution = solution;
  return C::kColumnCount;
}

void append_time(std::string& out, core::GpsTimeNs t) {
  if (t < 0) throw std::invalid_argument("CSV: time tag before the GPS epoch cannot be written as week/TOW");
  constexpr std::int64_t kWeekNs = core::kSecondsPerWeek * core::kNsPerSecond;
  const std::int64_t week = t / kWeekNs, tow_ns = t % kWeekNs;
  char buf[48];
  auto r = std::to_chars(buf, buf + sizeof buf, week);
  *r.ptr++ = ',';
  r = std::to_chars(r.ptr, buf + sizeof buf, tow_ns / core::kNsPerSecond);
  char* p = r.ptr;
  *p++ = '.';
  std::int64_t frac = tow_ns % core::kNsPerSecond;
  char digits[9];
  for (int i = 8; i >= 0; --i) {
    digits[i] = static_cast<char>('0' + frac % 10);
    frac /= 10;
  }
  int n = 9;
  while (n > 3 && digits[n - 1] == '0') --n;
  for (int i = 0; i < n; ++i) *p++ = digits[i];
  out.append(buf, p);
}

}  // namespace

bool NavcalCsvParser::looks_like_header(std::string_view line) {
  line = strip_line(line);
  detail::Fields<kMaxColumns> f;
  detail::split(line, ',', f);
  if (f.too_many()) return false;
  bool week = false, tow = false;
  for (std::size_t i = 0; i < f.count; ++i) {
    const auto c = column_of(trim(f[i]));
    week |= c == C::kWeek;
    tow |= c == C::kTow;
  }
  return week && tow;
}

bool NavcalCsvParser::parse_header(std::string_view line) {
  header_seen_ = true;
  detail::Fields<kMaxColumns> f;
  detail::split(line, ',', f);
  if (f.too_many()) return false;
  std::array<bool, kColumnCount> seen{};
  column_count_ = f.count;
  bool imu = false;
  for (std::size_t i = 0; i < f.count; ++i) {
    C c = column_of(trim(f[i]));
    if (c != C::kSkip && seen[c]) c = C::kSkip;
    if (c != C::kSkip) seen[c] = true;
    imu |= (c >= C::kGx && c <= C::kAz);
    columns_[i] = c;
  }
  kind_ = imu ? CsvKind::Imu : CsvKind::Nav;
  return seen[C::kWeek] && seen[C::kTow];
}

CsvRow NavcalCsvParser::parse_line(std::string_view raw) {
  CsvRow row;
  const std::string_view line = trim(strip_line(raw));
  if (line.empty() || line.front() == '#') return row;
  if (!header_seen_) {
    header_ok_ = parse_header(line);
    if (!header_ok_) row.fault = {ParseError::BadHeader, 0, "gps_week/gps_tow_s"};
    return row;
  }
  if (!header_ok_) {
    row.fault = {ParseError::BadHeader, 0, "gps_week/gps_tow_s"};
    return row;
  }
  detail::Fields<kMaxColumns> f;
  detail::split(line, ',', f);
  if (f.count != column_count_) {
    row.fault = {ParseError::FieldCount, 0, {}};
    return row;
  }
  std::array<double, kColumnCount> v;
  v.fill(core::NavEpoch::kNaN);
  long week = -1;
  std::int64_t tow_ns = -1;
  core::NavSolution solution = core::NavSolution::Unknown;
  for (std::size_t i = 0; i < column_count_; ++i) {
    const C c = columns_[i];
    if (c == C::kSkip) continue;
    const std::string_view s = trim(f[i]);
    const int field = static_cast<int>(i) + 1;
    if (c == C::kWeek) {
      if (s.empty()) { row.fault = {ParseError::MissingField, field, kNames[c]}; return row; }
      if (!detail::parse_long(s, week)) { row.fault = {ParseError::BadNumber, field, kNames[c]}; return row; }
      if (week < 0 || week > kMaxGpsWeek) { row.fault = {ParseError::OutOfRange, field, kNames[c]}; return row; }
      continue;
    }
    if (c == C::kTow) {
      if (s.empty()) { row.fault = {ParseError::MissingField, field, kNames[c]}; return row; }
      if (!detail::parse_seconds_ns(s, core::kSecondsPerWeek, tow_ns) || tow_ns >= core::kSecondsPerWeek * core::kNsPerSecond) {
        double d = 0;
        row.fault = {detail::parse_finite(s, d) ? ParseError::OutOfRange : ParseError::BadNumber, field, kNames[c]};
        return row;
      }
      continue;
    }
    if (s.empty()) continue;
    if (c == C::kSolution) {
      const auto sol = core::parse_nav_solution(s);
      if (!sol) { row.fault = {ParseError::OutOfRange, field, kNames[c]}; return row; }
      solution = *sol;
      continue;
    }
    if (!detail::parse_finite(s, v[c])) { row.fault = {ParseError::BadNumber, field, kNames[c]}; return row; }
  }
  const core::GpsTimeNs t = week * core::kSecondsPerWeek * core::kNsPerSecond + tow_ns;
  auto field_of = [&](C c) {
    for (std::size_t i = 0; i < column_count_; ++i)
      if (columns_[i] == c) return static_cast<int>(i) + 1;
    return 0;
  };
  if (kind_ == CsvKind::Imu) {
    row.imu.device_time_ns = t;
    row.imu.gyro_radps = {core::dps_to_radps(v[C::kGx]), core::dps_to_radps(v[C::kGy]), core::dps_to_radps(v[C::kGz])};
    row.imu.accel_mps2 = {v[C::kAx], v[C::kAy], v[C::kAz]};
    row.imu.temperature_c = v[C::kTemp];
    row.kind = CsvKind::Imu;
    return row;
  }
  if (const C bad = nav_epoch_of(t, v, solution, row.nav); bad != C::kColumnCount) {
    row.fault = {ParseError::OutOfRange, field_of(bad), kNames[bad]};
    return row;
  }
  row.kind = CsvKind::Nav;
  return row;
}

void append_nav_csv_row(std::string& out, const core::NavEpoch& e, bool solution) {
  append_time(out, e.t);
  const std::array<double, 9> cells = nav_cells(e);
  for (std::size_t i = 0; i < cells.size(); ++i) {
    out.push_back(',');
    append_fixed(out, cells[i], kNavDecimals[i]);
  }
  if (solution) {
    out.push_back(',');
    if (e.solution != core::NavSolution::Unknown) out.append(core::to_string(e.solution));
  }
  out.push_back('\n');
}

double fixed_round_trip(double v, int decimals) {
  static constexpr double kPow10[] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
  if (decimals < 0 || decimals >= static_cast<int>(std::size(kPow10)))
    throw std::invalid_argument("fixed_round_trip: decimals must be within 0…15");
  if (!(v == v)) return v;  // an empty cell, read as NaN
  // v·10^d = p + err exactly (10^d is exact for d ≤ 22). Where p is below 2^52
  // and its nearest integer n lies strictly within half a unit of v·10^d, n is
  // the integer of the correctly rounded fixed text, and n / 10^d, one correctly
  // rounded division of two exact doubles, is what from_chars reads from it.
  // Ties and near-ties, and magnitudes beyond, go through the text itself.
  const double scale = kPow10[decimals];
  const double p = v * scale;
  if (std::fabs(p) < 0x1p52) {
    const double err = std::fma(v, scale, -p);
    const double n = std::nearbyint(p);
    if (std::fabs(p - n) + std::fabs(err) < 0.5) return n / scale + 0.0;  // + 0.0: "-0.00" is written as "0.00"
  }
  std::string text;
  append_fixed(text, v, decimals);
  if (text.empty()) return core::NavEpoch::kNaN;  // too long for a cell: written empty
  double back = 0;
  if (!detail::parse_double(text, back)) throw std::logic_error("fixed_round_trip: the writer wrote '" + text + "'");
  return back;
}

std::optional<core::NavEpoch> nav_csv_round_trip(const core::NavEpoch& e) {
  if (e.t < 0 || e.t / (core::kSecondsPerWeek * core::kNsPerSecond) > kMaxGpsWeek) return std::nullopt;
  const std::array<double, 9> cells = nav_cells(e);
  std::array<double, NavcalCsvParser::kColumnCount> v;
  v.fill(core::NavEpoch::kNaN);
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const double back = fixed_round_trip(cells[i], kNavDecimals[i]);
    if (std::isinf(back)) return std::nullopt;  // the reader refuses "inf"
    v[static_cast<std::size_t>(C::kLat) + i] = back;
  }
  core::NavEpoch out;
  if (nav_epoch_of(e.t, v, e.solution, out) != C::kColumnCount) return std::nullopt;
  return out;
}

void append_imu_csv_row(std::string& out, const core::ImuSample& s) {
  append_time(out, s.device_time_ns);
  for (int i = 0; i < 3; ++i) {
    out.push_back(',');
    append_fixed(out, core::radps_to_dps(s.gyro_radps[i]), 9);
  }
  for (int i = 0; i < 3; ++i) {
    out.push_back(',');
    append_fixed(out, s.accel_mps2[i], 9);
  }
  out.push_back('\n');
}

namespace {
template <class T, class Append>
void write_rows(std::ostream& os, std::string_view header, std::span<const T> rows, Append append) {
  std::string buf;
  buf.reserve(1 << 16);
  buf.append(header);
  buf.push_back('\n');
  for (const T& r : rows) {
    append(buf, r);
    if (buf.size() > (1 << 16) - 256) {
      os.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      buf.clear();
    }
  }
  os.write(buf.data(), static_cast<std::streamsize>(buf.size()));
}
}  // namespace

void write_nav_csv(std::ostream& os, std::span<const core::NavEpoch> epochs) {
  const bool solution = std::any_of(epochs.begin(), epochs.end(),
                                    [](const core::NavEpoch& e) { return e.solution != core::NavSolution::Unknown; });
  write_rows(os, solution ? kNavCsvSolutionHeader : kNavCsvHeader, epochs,
             [solution](std::string& out, const core::NavEpoch& e) { append_nav_csv_row(out, e, solution); });
}

void write_imu_csv(std::ostream& os, std::span<const core::ImuSample> samples) {
  write_rows(os, kImuCsvHeader, samples, append_imu_csv_row);
}

}  // namespace navcal::drivers::formats
