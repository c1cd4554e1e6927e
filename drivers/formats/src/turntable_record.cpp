#include "navcal/drivers/formats/turntable_record.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <istream>
#include <iterator>
#include <map>
#include <ostream>
#include <optional>
#include <sstream>
#include <system_error>

#include "navcal/core/units.hpp"

namespace navcal::drivers::formats {

namespace {

enum Col : std::size_t { kTime, kStep, kTest, kOrient, kHeading, kRate, kGx, kGy, kGz, kAx, kAy, kAz, kCols };

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::string format_message(const std::string& source, std::size_t line, const std::string& column,
                           const std::string& problem) {
  std::string m = source + ": ";
  if (line > 0) m += "line " + std::to_string(line);
  if (!column.empty()) m += (line > 0 ? ", column " : "column ") + column;
  return m + ": " + problem;
}

/// Whole-cell finite number (from_chars must consume everything).
std::optional<double> number(std::string_view cell) {
  if (cell.empty()) return std::nullopt;
  if (cell.front() == '+') cell.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v, std::chars_format::general);
  if (ec != std::errc() || p != cell.data() + cell.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

struct StepState {
  double last_time_s;
  std::size_t last_line;
  core::TurntableTest test;
  core::AxisUp orientation;
  std::size_t first_line;
};

}  // namespace

TurntableRecordError::TurntableRecordError(std::string source, std::size_t line, std::string column,
                                           const std::string& problem)
    : std::invalid_argument(format_message(source, line, column, problem)),
      source_(std::move(source)),
      line_(line),
      column_(std::move(column)) {}

std::vector<core::TurntableRow> parse_turntable_record(std::string_view text, std::string_view source_view,
                                                       const TurntableRecordReadOptions& options) {
  const std::string source(source_view);
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  const std::size_t total = text.size();

  std::vector<core::TurntableRow> rows;
  // Capacity from the line count, so a large record is allocated once.
  std::size_t newlines = 0;
  for (char c : text) newlines += c == '\n';
  rows.reserve(newlines);

  std::array<std::size_t, kCols> where{};  // cell index of each column
  std::size_t cells_expected = 0;
  bool header = false;
  std::map<std::string, StepState, std::less<>> steps;
  std::vector<std::string_view> cells;
  std::size_t line_no = 0, pos = 0, next_progress = 1 << 22;

  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (options.progress && pos >= next_progress) {
      options.progress(std::min(pos, total), total);
      next_progress = pos + (1 << 22);
    }
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string_view trimmed = trim(line);
    if (trimmed.empty() || trimmed.front() == '#') continue;

    cells.clear();
    for (std::size_t b = 0;;) {
      const std::size_t c = line.find(',', b);
      cells.push_back(trim(line.substr(b, c == std::string_view::npos ? std::string_view::npos : c - b)));
      if (c == std::string_view::npos) break;
      b = c + 1;
    }

    if (!header) {
      std::array<bool, kCols> seen{};
      for (std::size_t i = 0; i < cells.size(); ++i) {
        for (std::size_t c = 0; c < kCols; ++c) {
          if (cells[i] != kTurntableRecordColumns[c]) continue;
          if (seen[c]) throw TurntableRecordError(source, line_no, std::string(cells[i]), "column named twice in the header");
          seen[c] = true;
          where[c] = i;
        }
      }
      for (std::size_t c = 0; c < kCols; ++c)
        if (!seen[c])
          throw TurntableRecordError(source, line_no, std::string(kTurntableRecordColumns[c]),
                                     "the header has no such column (a turntable record needs time_s, step, test, "
                                     "orientation, heading_deg, rate_dps, gyro_{x,y,z}_dps, accel_{x,y,z}_mps2)");
      cells_expected = cells.size();
      header = true;
      continue;
    }

    if (cells.size() != cells_expected)
      throw TurntableRecordError(source, line_no, "",
                                 std::to_string(cells.size()) + " cells, the header has " + std::to_string(cells_expected));

    auto num = [&](Col c) {
      const auto v = number(cells[where[c]]);
      if (!v)
        throw TurntableRecordError(source, line_no, std::string(kTurntableRecordColumns[c]),
                                   "'" + std::string(cells[where[c]]) + "' is not a finite number");
      return *v;
    };

    core::TurntableRow r;
    r.time_s = num(kTime);
    const std::string_view step = cells[where[kStep]];
    if (step.empty()) throw TurntableRecordError(source, line_no, "step", "empty step name");
    r.step = std::string(step);
    const auto test = core::parse_turntable_test(cells[where[kTest]]);
    if (!test)
      throw TurntableRecordError(source, line_no, "test",
                                 "'" + std::string(cells[where[kTest]]) + "' is not rate, four_position, six_position or static");
    r.test = *test;
    const auto orient = core::parse_axis_up(cells[where[kOrient]]);
    if (!orient)
      throw TurntableRecordError(source, line_no, "orientation",
                                 "'" + std::string(cells[where[kOrient]]) + "' is not one of +x, -x, +y, -y, +z, -z");
    r.orientation = *orient;
    r.heading_rad = core::deg_to_rad(num(kHeading));
    r.rate_radps = core::dps_to_radps(num(kRate));
    r.gyro_radps = {core::dps_to_radps(num(kGx)), core::dps_to_radps(num(kGy)), core::dps_to_radps(num(kGz))};
    r.accel_mps2 = {num(kAx), num(kAy), num(kAz)};

    auto it = steps.find(step);
    if (it == steps.end()) {
      steps.emplace(r.step, StepState{r.time_s, line_no, r.test, r.orientation, line_no});
    } else {
      StepState& s = it->second;
      if (!(r.time_s > s.last_time_s))
        throw TurntableRecordError(
            source, line_no, "time_s",
            "time " + std::string(cells[where[kTime]]) + " s of step '" + r.step + "' does not increase (line " +
                std::to_string(s.last_line) + " has " + std::to_string(s.last_time_s) +
                " s): unsorted or duplicated samples, often two acquisitions merged");
      if (r.test != s.test)
        throw TurntableRecordError(source, line_no, "test",
                                   "step '" + r.step + "' is '" + std::string(core::to_string(s.test)) + "' at line " +
                                       std::to_string(s.first_line) + " and '" + std::string(core::to_string(r.test)) + "' here");
      if (r.orientation != s.orientation)
        throw TurntableRecordError(source, line_no, "orientation",
                                   "step '" + r.step + "' is '" + std::string(core::to_string(s.orientation)) +
                                       "' at line " + std::to_string(s.first_line) + " and '" +
                                       std::string(core::to_string(r.orientation)) + "' here");
      s.last_time_s = r.time_s;
      s.last_line = line_no;
    }
    rows.push_back(std::move(r));
  }
  if (!header) throw TurntableRecordError(source, 0, "", "no header line (an empty file?)");
  if (options.progress) options.progress(total, total);
  return rows;
}

std::vector<core::TurntableRow> read_turntable_record(std::istream& in, std::string_view source,
                                                      const TurntableRecordReadOptions& options) {
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw TurntableRecordError(std::string(source), 0, "", "read error");
  return parse_turntable_record(text, source, options);
}


namespace {

/// Shortest round-trip form of a double.
void put_number(std::string& line, double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  line.append(buf.data(), r.ptr);
}

}  // namespace

std::string turntable_record_header() {
  std::string h;
  for (const auto name : kTurntableRecordColumns) {
    if (!h.empty()) h += ',';
    h += name;
  }
  return h;
}

std::string format_turntable_row(const core::TurntableRow& r) {
  if (r.step.empty() || r.step.find_first_of(",\r\n") != std::string::npos)
    throw std::invalid_argument("turntable record: a step name must be non-empty and hold no comma or line break, got '" + r.step + "'");
  std::string line;
  line.reserve(160);
  put_number(line, r.time_s);
  line += ',';
  line += r.step;
  line += ',';
  line += core::to_string(r.test);
  line += ',';
  line += core::to_string(r.orientation);
  line += ',';
  put_number(line, core::rad_to_deg(r.heading_rad));
  line += ',';
  put_number(line, core::radps_to_dps(r.rate_radps));
  for (int i = 0; i < 3; ++i) {
    line += ',';
    put_number(line, core::radps_to_dps(r.gyro_radps[i]));
  }
  for (int i = 0; i < 3; ++i) {
    line += ',';
    put_number(line, r.accel_mps2[i]);
  }
  line += '\n';
  return line;
}

void write_turntable_record(std::ostream& out, std::span<const core::TurntableRow> rows) {
  out << turntable_record_header() << '\n';
  for (const auto& r : rows) out << format_turntable_row(r);
}

}  // namespace navcal::drivers::formats
