#include "navcal/drivers/formats/sbg_text.hpp"

#include <cmath>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/time_tags.hpp"
#include "text_fields.hpp"

namespace navcal::drivers::formats {
namespace {

using detail::is_space;
using detail::trim;

struct Known {
  std::string_view name;
  SbgTextParser::Column column;
};
constexpr Known kKnown[] = {
    {"GPS Time (S)", SbgTextParser::kTime},         {"Roll", SbgTextParser::kRoll},
    {"Pitch", SbgTextParser::kPitch},               {"Yaw", SbgTextParser::kYaw},
    {"Latitude", SbgTextParser::kLat},              {"Longitude", SbgTextParser::kLon},
    {"Altitude MSL (m)", SbgTextParser::kAltMsl},   {"Velocity North (m/s)", SbgTextParser::kVn},
    {"Velocity East (m/s)", SbgTextParser::kVe},    {"Velocity Down (m/s)", SbgTextParser::kVd},
    {"Velocity Up (m/s)", SbgTextParser::kVu},
};
constexpr std::string_view kColumnNames[] = {"GPS Time (S)", "Roll", "Pitch", "Yaw", "Latitude", "Longitude",
                                             "Altitude MSL (m)", "Velocity North (m/s)", "Velocity East (m/s)",
                                             "Velocity Down (m/s)", "Velocity Up (m/s)"};

char lower(char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }

bool iequal(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (lower(a[i]) != lower(b[i])) return false;
  return true;
}

// The same words separated by any run of spaces/tabs.
bool words_equal(std::string_view text, std::string_view name) {
  std::size_t i = 0, j = 0;
  while (true) {
    while (i < text.size() && is_space(text[i])) ++i;
    while (j < name.size() && name[j] == ' ') ++j;
    if (i == text.size() || j == name.size()) return i == text.size() && j == name.size();
    const std::size_t i0 = i, j0 = j;
    while (i < text.size() && !is_space(text[i])) ++i;
    while (j < name.size() && name[j] != ' ') ++j;
    if (!iequal(text.substr(i0, i - i0), name.substr(j0, j - j0))) return false;
  }
}

SbgTextParser::Column column_of(std::string_view name) {
  for (const auto& k : kKnown)
    if (words_equal(name, k.name)) return k.column;
  return SbgTextParser::kSkip;
}

std::size_t count_words(std::string_view s) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.size();) {
    while (i < s.size() && is_space(s[i])) ++i;
    if (i == s.size()) break;
    ++n;
    while (i < s.size() && !is_space(s[i])) ++i;
  }
  return n;
}

// The first `words` words of s and the rest.
std::string_view take_words(std::string_view s, std::size_t words, std::string_view& rest) {
  std::size_t i = 0;
  while (i < s.size() && is_space(s[i])) ++i;
  const std::size_t start = i;
  for (std::size_t w = 0; w < words; ++w) {
    while (i < s.size() && is_space(s[i])) ++i;
    while (i < s.size() && !is_space(s[i])) ++i;
  }
  rest = s.substr(i);
  return s.substr(start, i - start);
}

template <std::size_t N>
void split_ws(std::string_view s, detail::Fields<N>& out) {
  out.count = 0;
  std::size_t i = 0;
  while (true) {
    while (i < s.size() && is_space(s[i])) ++i;
    if (i == s.size()) return;
    const std::size_t start = i;
    while (i < s.size() && !is_space(s[i])) ++i;
    if (out.count == N) {
      out.count = N + 1;
      return;
    }
    out.f[out.count++] = s.substr(start, i - start);
  }
}

std::string_view strip_line(std::string_view line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  if (line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);  // UTF-8 byte-order mark
  return line;
}

}  // namespace

bool SbgTextParser::looks_like_header(std::string_view line) {
  line = trim(strip_line(line));
  std::string_view rest;
  return words_equal(take_words(line, 3, rest), "GPS Time (S)") || line.find("GPS Time (S)") != std::string_view::npos;
}

bool SbgTextParser::parse_header(std::string_view line) {
  header_seen_ = true;
  tabs_ = line.find('\t') != std::string_view::npos;
  column_count_ = 0;
  std::array<bool, kColumnCount> seen{};
  auto add = [&](Column c) {
    if (column_count_ == kMaxColumns) return false;
    if (c != kSkip && seen[c]) c = kSkip;  // a repeated name: the first one counts
    if (c != kSkip) seen[c] = true;
    columns_[column_count_++] = c;
    return true;
  };
  if (tabs_) {
    detail::Fields<kMaxColumns> f;
    detail::split(line, '\t', f);
    if (f.too_many()) return false;
    for (std::size_t i = 0; i < f.count; ++i) add(column_of(trim(f[i])));
  } else {
    // Greedy: at each position the longest known name that matches, else one word.
    std::string_view rest = line;
    while (count_words(rest) > 0) {
      std::size_t best_words = 0;
      Column best = kSkip;
      for (const auto& k : kKnown) {
        const std::size_t w = count_words(k.name);
        std::string_view after;
        if (w > best_words && words_equal(take_words(rest, w, after), k.name)) {
          best_words = w;
          best = k.column;
        }
      }
      take_words(rest, best_words == 0 ? 1 : best_words, rest);
      if (!add(best)) return false;
    }
  }
  return seen[kTime];
}

Parsed<core::NavEpoch> SbgTextParser::parse_line(std::string_view raw) {
  const std::string_view line = strip_line(raw);
  const std::string_view t = trim(line);
  if (t.empty() || t.front() == '#') return {};
  if (!header_seen_ || (!header_ok_ && looks_like_header(t))) {
    header_ok_ = parse_header(t);
    if (!header_ok_) return {std::nullopt, {ParseError::BadHeader, 0, "GPS Time (S)"}};
    return {};
  }
  if (!header_ok_) return {std::nullopt, {ParseError::BadHeader, 0, "GPS Time (S)"}};

  detail::Fields<kMaxColumns> f;
  if (tabs_) {
    // Split the untrimmed line: a leading tab is an empty first cell.
    std::string_view row = line;
    while (!row.empty() && row.back() == ' ') row.remove_suffix(1);
    detail::split(row, '\t', f);
    // A trailing tab (an empty last cell); with kMaxColumns columns the surplus
    // cell is not stored (count only says "too many"), so the row is refused.
    if (column_count_ < kMaxColumns && f.count == column_count_ + 1 && trim(f[column_count_]).empty())
      f.count = column_count_;
  } else {
    split_ws(t, f);
  }
  if (f.count != column_count_) return {std::nullopt, {ParseError::FieldCount, 0, {}}};
  std::array<double, kColumnCount> v;
  v.fill(core::NavEpoch::kNaN);
  for (std::size_t i = 0; i < column_count_; ++i) {
    const Column c = columns_[i];
    if (c == kSkip) continue;
    const std::string_view s = trim(f[i]);
    const int field = static_cast<int>(i) + 1;
    if (s.empty()) {
      if (c == kTime) return {std::nullopt, {ParseError::MissingField, field, kColumnNames[c]}};
      continue;
    }
    if (!detail::parse_finite(s, v[c])) return {std::nullopt, {ParseError::BadNumber, field, kColumnNames[c]}};
  }
  core::NavEpoch e;
  std::int64_t tow_ns = 0;
  const int time_field = [&] {
    for (std::size_t i = 0; i < column_count_; ++i)
      if (columns_[i] == kTime) return static_cast<int>(i) + 1;
    return 0;
  }();
  if (!(v[kTime] >= 0.0) || v[kTime] > 1e9) return {std::nullopt, {ParseError::OutOfRange, time_field, kColumnNames[kTime]}};
  // Exact decimal → ns for the time column.
  for (std::size_t i = 0; i < column_count_; ++i)
    if (columns_[i] == kTime && !detail::parse_seconds_ns(trim(f[i]), 1'000'000'000, tow_ns))
      return {std::nullopt, {ParseError::BadNumber, time_field, kColumnNames[kTime]}};
  if (opt_.gps_week < 0 || opt_.gps_week > kMaxGpsWeek) return {std::nullopt, {ParseError::OutOfRange, time_field, "GPS week option"}};
  e.t = opt_.gps_week * core::kSecondsPerWeek * core::kNsPerSecond + tow_ns;

  auto column_field = [&](Column c) {
    for (std::size_t i = 0; i < column_count_; ++i)
      if (columns_[i] == c) return static_cast<int>(i) + 1;
    return 0;
  };
  auto out_of_range = [&](Column c) { return Parsed<core::NavEpoch>{std::nullopt, {ParseError::OutOfRange, column_field(c), kColumnNames[c]}}; };
  if (std::fabs(v[kLat]) > 90.0) return out_of_range(kLat);
  if (std::fabs(v[kLon]) > 180.0) return out_of_range(kLon);
  if (std::fabs(v[kRoll]) > 180.0) return out_of_range(kRoll);
  if (std::fabs(v[kPitch]) > 90.0) return out_of_range(kPitch);
  if (std::fabs(v[kYaw]) > 360.0) return out_of_range(kYaw);
  e.roll_rad = core::deg_to_rad(v[kRoll]);
  e.pitch_rad = core::deg_to_rad(v[kPitch]);
  if (v[kYaw] == v[kYaw]) {
    double yaw = std::fmod(v[kYaw], 360.0);
    if (yaw < 0) yaw += 360.0;
    if (yaw >= 360.0) yaw = 0.0;
    e.heading_rad = core::deg_to_rad(yaw);
  }
  e.lat_rad = core::deg_to_rad(v[kLat]);
  e.lon_rad = core::deg_to_rad(v[kLon]);
  e.height_m = v[kAltMsl];
  const double vu = v[kVu] == v[kVu] ? v[kVu] : -v[kVd];
  e.v_enu_mps = {v[kVe], v[kVn], vu};
  return {e, {}};
}

}  // namespace navcal::drivers::formats
