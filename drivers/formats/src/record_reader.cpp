#include "navcal/drivers/formats/record_reader.hpp"

#include <algorithm>
#include <cstring>
#include <istream>
#include <string>

#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/sbg_text.hpp"
#include "text_fields.hpp"

namespace navcal::drivers::formats {
namespace {

constexpr std::int64_t kWeekNs = core::kSecondsPerWeek * core::kNsPerSecond;

bool is_upper_alnum(char c) { return (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); }

// "#NAMEA," with an upper-case name ending in 'A' (NovAtel ASCII).
bool looks_like_novatel(std::string_view line) {
  const auto hash = line.find('#');
  if (hash == std::string_view::npos) return false;
  std::size_t i = hash + 1;
  while (i < line.size() && is_upper_alnum(line[i])) ++i;
  return i - hash >= 4 && i < line.size() && line[i] == ',' && line[i - 1] == 'A' && line.find(';', i) != std::string_view::npos;
}

/// True when the line holds a byte outside printable ASCII (0x20 … 0x7E): no
/// NMEA sentence or NovAtel ASCII log does, so such a line is a damaged one.
/// Eight bytes at a time: a byte < 0x20 or ≥ 0x7F sets its high bit in
/// (w − 0x20…) | (w + 0x01…) | w (carries between bytes only ever come from a
/// byte that is itself flagged).
bool has_binary_bytes(std::string_view line) {
  constexpr std::uint64_t kOnes = 0x0101010101010101ULL, kHigh = 0x8080808080808080ULL;
  std::size_t i = 0;
  for (; i + 8 <= line.size(); i += 8) {
    std::uint64_t w;
    std::memcpy(&w, line.data() + i, 8);
    if (((w - kOnes * 0x20) | (w + kOnes) | w) & kHigh) break;
  }
  for (; i < line.size(); ++i) {
    const auto c = static_cast<unsigned char>(line[i]);
    if (c < 0x20 || c >= 0x7F) return true;
  }
  return false;
}

NmeaSentence dollar_sentence(std::string_view line) {
  const auto d = line.find('$');
  if (d == std::string_view::npos) return NmeaSentence::Other;
  return nmea_sentence_type(line.substr(d + 1));
}

}  // namespace

std::string_view to_string(Format f) {
  switch (f) {
    case Format::Auto: return "auto";
    case Format::Gpfpd: return "gpfpd";
    case Format::Inspvax: return "inspvax";
    case Format::Sbg: return "sbg";
    case Format::Nmea: return "nmea";
    case Format::Csv: return "csv";
  }
  return "unknown";
}

std::optional<Format> parse_format(std::string_view name) {
  for (Format f : {Format::Auto, Format::Gpfpd, Format::Inspvax, Format::Sbg, Format::Nmea, Format::Csv})
    if (to_string(f) == name) return f;
  return std::nullopt;
}

std::optional<Format> detect_format(std::string_view head, std::size_t max_lines) {
  bool gpfpd = false, novatel = false, nmea = false, sbg = false, csv = false;
  std::size_t lines = 0;
  while (!head.empty() && lines < max_lines) {
    const auto end = head.find_first_of("\r\n");
    const std::string_view line = head.substr(0, end);
    head.remove_prefix(end == std::string_view::npos ? head.size() : end + 1);
    if (detail::trim(line).empty()) continue;
    ++lines;
    switch (dollar_sentence(line)) {
      case NmeaSentence::Gpfpd:
      case NmeaSentence::Gtimu: gpfpd = true; break;
      case NmeaSentence::Gga:
      case NmeaSentence::Rmc:
      case NmeaSentence::Vtg:
      case NmeaSentence::Hdt:
      case NmeaSentence::Gst:
      case NmeaSentence::Zda: nmea = true; break;
      case NmeaSentence::Other: break;
    }
    novatel |= looks_like_novatel(line);
    sbg |= SbgTextParser::looks_like_header(line);
    csv |= NavcalCsvParser::looks_like_header(line);
  }
  if (gpfpd) return Format::Gpfpd;
  if (novatel) return Format::Inspvax;
  if (nmea) return Format::Nmea;
  if (sbg) return Format::Sbg;
  if (csv) return Format::Csv;
  return std::nullopt;
}

std::string LineDiagnostic::text() const {
  std::string s = "line " + std::to_string(line);
  if (field > 0) s += ", field " + std::to_string(field);
  if (!field_name.empty()) s += " (" + field_name + ")";
  s += ": ";
  s += to_string(error);
  return s;
}

std::uint64_t RecordStats::rejected_total() const {
  std::uint64_t n = 0;
  for (auto v : rejected) n += v;
  return n;
}

std::string ParsedRecord::summary() const {
  std::string s = "format: ";
  s += to_string(format);
  s += "\n";
  if (!error.empty()) s += "error: " + error + "\n";
  s += "lines: " + std::to_string(stats.lines) + " (accepted " + std::to_string(stats.accepted) + ", ignored " +
       std::to_string(stats.ignored) + ", rejected " + std::to_string(stats.rejected_total()) + ")\n";
  s += "navigation epochs: " + std::to_string(nav.size()) + ", IMU samples: " + std::to_string(imu.size()) + "\n";
  if (stats.skipped_bytes > 0) s += "garbage bytes skipped: " + std::to_string(stats.skipped_bytes) + "\n";
  for (std::size_t i = 1; i < kParseErrorCount; ++i)
    if (stats.rejected[i] > 0)
      s += "  rejected, " + std::string(to_string(static_cast<ParseError>(i))) + ": " + std::to_string(stats.rejected[i]) + "\n";
  for (const auto& d : diagnostics) s += "  " + d.text() + "\n";
  return s;
}

void merge_epoch(core::NavEpoch& into, const core::NavEpoch& from) {
  const auto fill = [](double& a, double b) {
    if (!(a == a)) a = b;
  };
  if (!(into.lat_rad == into.lat_rad) && from.lat_rad == from.lat_rad) {
    into.lat_rad = from.lat_rad;
    into.lon_rad = from.lon_rad;
  }
  fill(into.height_m, from.height_m);
  for (int i = 0; i < 3; ++i) fill(into.v_enu_mps[i], from.v_enu_mps[i]);
  fill(into.heading_rad, from.heading_rad);
  fill(into.pitch_rad, from.pitch_rad);
  fill(into.roll_rad, from.roll_rad);
  if (into.solution == core::NavSolution::Unknown) into.solution = from.solution;
  if (into.satellites < 0) into.satellites = from.satellites;
  fill(into.pdop, from.pdop);
}

// ---------------------------------------------------------------- reader

struct RecordReader::Impl {
  Impl(Format f, ReadOptions o)
      : requested(f),
        opt(std::move(o)),
        framer(opt.max_line),
        nmea(NmeaEpochOptions{opt.leap_seconds, opt.utc_date, 4096}),
        sbg(SbgTextOptions{opt.sbg_gps_week}) {
    if (f != Format::Auto) start(f);
  }

  Format requested;
  ReadOptions opt;
  ParsedRecord out;
  bool started = false;
  std::string head;  // bytes held for detection
  LineFramer framer;
  NmeaEpochAssembler nmea;
  std::vector<core::NavEpoch> scratch;
  SbgTextParser sbg;
  NavcalCsvParser csv;

  std::size_t expected_lines = 0;

  // Nav formats get room for one epoch per line (NMEA: per two sentences);
  // the CSV's kind is known at its header (see reserve_csv).
  void reserve_for_format() {
    if (expected_lines == 0) return;
    switch (out.format) {
      case Format::Gpfpd:
      case Format::Inspvax:
      case Format::Sbg: out.nav.reserve(expected_lines); break;
      case Format::Nmea: out.nav.reserve(expected_lines / 2 + 1); break;
      case Format::Csv:
      case Format::Auto: break;
    }
  }

  void reserve_csv() {
    if (expected_lines == 0) return;
    if (csv.kind() == CsvKind::Nav) out.nav.reserve(expected_lines);
    else if (csv.kind() == CsvKind::Imu) out.imu.reserve(expected_lines);
    expected_lines = 0;
  }

  void start(Format f) {
    out.format = f;
    started = true;
    reserve_for_format();
    const bool text = f == Format::Sbg || f == Format::Csv;
    framer = LineFramer(opt.max_line, text ? LineFramer::Mode::AnyLine : LineFramer::Mode::StartCharacter);
  }

  core::GpsTimeNs resolve_week(core::GpsTimeNs t) const {
    if (!opt.reference_week || t < 0) return t;
    const long week = static_cast<long>(t / kWeekNs);
    if (week == 0 || week >= 1024) return t;
    const long full = resolve_week_rollover(week, *opt.reference_week);
    return t + static_cast<core::GpsTimeNs>(full - week) * kWeekNs;
  }

  std::uint64_t last_rejected_line = 0;  // physical line of the last rejection

  /// Counts a rejected line once per physical line: a line cut short and the
  /// damaged tail that follows it on the same line are one damaged line.
  void reject(const LineFault& f) {
    if (framer.line_number() == last_rejected_line && last_rejected_line != 0) return;
    last_rejected_line = framer.line_number();
    ++out.stats.rejected[static_cast<std::size_t>(f.error)];
    if (out.diagnostics.size() < opt.max_diagnostics)
      out.diagnostics.push_back({framer.line_number(), f.error, f.field, std::string(f.field_name)});
  }

  void emit_nav(const core::NavEpoch& e) {
    if (!out.nav.empty() && out.nav.back().t == e.t) merge_epoch(out.nav.back(), e);
    else out.nav.push_back(e);
  }

  void drain_nmea() {
    for (const auto& e : scratch) emit_nav(e);
    scratch.clear();
  }

  void imu_line(std::string_view line) {
    const GtimuParse r = parse_gtimu(line);
    if (!r.sample) return reject({r.error, 0, {}});
    core::ImuSample s = *r.sample;
    s.device_time_ns = resolve_week(s.device_time_ns);
    out.imu.push_back(s);
    ++out.stats.accepted;
  }

  template <class P>
  bool take(const P& p) {
    if (!p.value) {
      reject(p.fault);
      return false;
    }
    ++out.stats.accepted;
    return true;
  }

  void dollar_line(std::string_view line, bool nmea_mode) {
    const Checked c = check_nmea(line);
    if (c.error != ParseError::None) return reject({c.error, 0, {}});
    const NmeaSentence type = nmea_sentence_type(c.body);
    if (type == NmeaSentence::Gtimu) return imu_line(line);
    if (!nmea_mode) {
      if (type != NmeaSentence::Gpfpd) {
        ++out.stats.ignored;
        return;
      }
      auto p = parse_gpfpd_body(c.body, opt.gpfpd_status);
      if (!take(p)) return;
      p.value->epoch.t = resolve_week(p.value->epoch.t);
      emit_nav(p.value->epoch);
      return;
    }
    switch (type) {
      case NmeaSentence::Gga:
        if (auto p = parse_gga_body(c.body); take(p)) nmea.add(*p.value, scratch);
        break;
      case NmeaSentence::Rmc:
        if (auto p = parse_rmc_body(c.body); take(p)) nmea.add(*p.value, scratch);
        break;
      case NmeaSentence::Zda:
        if (auto p = parse_zda_body(c.body); take(p)) nmea.add(*p.value, scratch);
        break;
      case NmeaSentence::Gst:
        if (auto p = parse_gst_body(c.body); take(p)) nmea.add(*p.value, scratch);
        break;
      case NmeaSentence::Vtg:
        if (auto p = parse_vtg_body(c.body); take(p)) nmea.add(*p.value);
        break;
      case NmeaSentence::Hdt:
        if (auto p = parse_hdt_body(c.body); take(p)) nmea.add(*p.value);
        break;
      default: ++out.stats.ignored; return;
    }
    drain_nmea();
  }

  void novatel_line(std::string_view line) {
    const auto log = check_novatel(line);
    if (!log.value) return reject(log.fault);
    const NovatelLog& l = *log.value;
    if (l.name == "INSPVAA" || l.name == "INSPVAXA") {
      auto p = l.name == "INSPVAA" ? parse_inspva(l) : parse_inspvax(l);
      if (!take(p)) return;
      p.value->t = resolve_week(p.value->t);
      emit_nav(*p.value);
    } else if (l.name == "RAWIMUA" || l.name == "CORRIMUDATAA") {
      auto p = l.name == "RAWIMUA" ? parse_rawimu(l, opt.novatel_imu) : parse_corrimudata(l, opt.novatel_imu);
      if (!take(p)) return;
      p.value->device_time_ns = resolve_week(p.value->device_time_ns);
      out.imu.push_back(*p.value);
    } else {
      ++out.stats.ignored;
    }
  }

  void on_line(std::string_view line) {
    ++out.stats.lines;
    switch (out.format) {
      case Format::Gpfpd:
      case Format::Nmea:
      case Format::Inspvax:
        // Binary bytes in a line are damage, whatever the line looks like after
        // them: the framer cuts a line at a '$' or '#' among the bytes, so its
        // tail may start with the other format's start character and would
        // otherwise pass as a line of another type ("ignored"). A line cut short
        // by such a byte is one too (the framer skipped it: its tail is this line).
        if (framer.follows_cut()) reject({ParseError::Cut, 0, {}});
        if (has_binary_bytes(line)) return reject({ParseError::Binary, 0, {}});
        break;
      case Format::Sbg:
      case Format::Csv:
      case Format::Auto: break;
    }
    switch (out.format) {
      case Format::Gpfpd:
      case Format::Nmea:
        if (line.front() == '$') dollar_line(line, out.format == Format::Nmea);
        else ++out.stats.ignored;
        break;
      case Format::Inspvax:
        if (line.front() == '#') novatel_line(line);
        else ++out.stats.ignored;
        break;
      case Format::Sbg: {
        const auto p = sbg.parse_line(line);
        if (p.value) {
          ++out.stats.accepted;
          emit_nav(*p.value);
        } else if (p.fault) {
          reject(p.fault);
          if (p.fault.error == ParseError::BadHeader && out.error.empty())
            out.error = "sbgCenter export: the header row has no 'GPS Time (S)' column (line " +
                        std::to_string(framer.line_number()) + ")";
        } else {
          ++out.stats.ignored;
        }
        break;
      }
      case Format::Csv: {
        const CsvRow r = csv.parse_line(line);
        if (expected_lines != 0 && csv.kind() != CsvKind::Unknown) reserve_csv();
        if (r.kind == CsvKind::Nav) {
          ++out.stats.accepted;
          core::NavEpoch e = r.nav;
          e.t = resolve_week(e.t);
          emit_nav(e);
        } else if (r.kind == CsvKind::Imu) {
          ++out.stats.accepted;
          core::ImuSample s = r.imu;
          s.device_time_ns = resolve_week(s.device_time_ns);
          out.imu.push_back(s);
        } else if (r.fault) {
          reject(r.fault);
          if (r.fault.error == ParseError::BadHeader && out.error.empty())
            out.error = "navcal CSV: the header row needs gps_week and gps_tow_s columns (line " +
                        std::to_string(framer.line_number()) + ")";
        } else {
          ++out.stats.ignored;
        }
        break;
      }
      case Format::Auto: break;
    }
  }

  void feed(std::string_view bytes) {
    if (out.format == Format::Auto) return;  // undetectable: nothing to read
    framer.push(bytes, [this](std::string_view line) { on_line(line); });
  }

  void push(std::string_view bytes) {
    if (started) return feed(bytes);
    const std::size_t room = opt.detect_bytes > head.size() ? opt.detect_bytes - head.size() : 0;
    const std::size_t take = std::min(room, bytes.size());
    head.append(bytes.substr(0, take));
    if (head.size() >= opt.detect_bytes) {
      detect_and_replay();
      feed(bytes.substr(take));
    }
  }

  void detect_and_replay() {
    const auto f = detect_format(head);
    if (!f) {
      out.error = "cannot detect the record format from the first " + std::to_string(head.size()) +
                  " bytes: expected $GPFPD/$GTIMU, NMEA GGA/RMC/…, NovAtel #…A logs, an sbgCenter 'GPS Time (S)' "
                  "header or a navcal CSV gps_week,gps_tow_s header; name the format explicitly";
      started = true;  // drop the rest
      head.clear();
      return;
    }
    start(*f);
    std::string h = std::move(head);
    head.clear();
    feed(h);
  }

  ParsedRecord finish() {
    if (!started) detect_and_replay();
    if (out.format != Format::Auto) {
      framer.finish([this](std::string_view line) { on_line(line); });
      nmea.finish(scratch);
      drain_nmea();
      out.stats.rejected[static_cast<std::size_t>(ParseError::NoDate)] += nmea.undated_dropped();
      out.stats.ignored += nmea.untimed_dropped();
      out.stats.rejected[static_cast<std::size_t>(ParseError::Overlong)] += framer.overlong();
      out.stats.skipped_bytes = framer.skipped_bytes();
      if (nmea.undated_dropped() > 0 && out.error.empty() && out.nav.empty())
        out.error = "NMEA record without a date: no RMC or ZDA sentence; give the UTC date of the first epoch";
      if (out.error.empty() && out.nav.empty() && out.imu.empty() && out.stats.rejected_total() > 0)
        out.error = "no valid record in the input (" + std::to_string(out.stats.rejected_total()) + " lines rejected)";
    }
    return std::move(out);
  }
};

RecordReader::RecordReader(Format format, ReadOptions options) : impl_(std::make_unique<Impl>(format, std::move(options))) {}
RecordReader::~RecordReader() = default;
RecordReader::RecordReader(RecordReader&&) noexcept = default;
RecordReader& RecordReader::operator=(RecordReader&&) noexcept = default;

void RecordReader::expect_lines(std::size_t lines) {
  impl_->expected_lines = lines;
  if (impl_->started) impl_->reserve_for_format();
}
void RecordReader::push(std::string_view bytes) { impl_->push(bytes); }
ParsedRecord RecordReader::finish() { return impl_->finish(); }

ParsedRecord read_record(std::string_view data, Format format, const ReadOptions& options) {
  if (format == Format::Auto) {
    const auto f = detect_format(data.substr(0, options.detect_bytes));
    if (f) format = *f;
  }
  RecordReader r(format, options);
  // A cheap pass (vectorised count) buys one allocation instead of ~20 regrowths.
  r.expect_lines(static_cast<std::size_t>(std::count(data.begin(), data.end(), '\n')) + 1);
  r.push(data);
  return r.finish();
}

ParsedRecord read_record(std::istream& in, Format format, const ReadOptions& options) {
  constexpr std::streamoff kWholeLimit = std::streamoff{1} << 30;
  const std::streampos here = in.tellg();
  if (here != std::streampos(-1) && in.seekg(0, std::ios::end)) {
    const std::streamoff size = in.tellg() - here;
    in.seekg(here);
    if (size >= 0 && size <= kWholeLimit && in) {
      std::string data(static_cast<std::size_t>(size), '\0');
      in.read(data.data(), static_cast<std::streamsize>(size));
      data.resize(static_cast<std::size_t>(in.gcount()));
      return read_record(std::string_view(data), format, options);
    }
  }
  in.clear();
  if (here != std::streampos(-1)) in.seekg(here);
  RecordReader r(format, options);
  std::string buf(1 << 20, '\0');
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto n = in.gcount();
    if (n <= 0) break;
    r.push(std::string_view(buf.data(), static_cast<std::size_t>(n)));
  }
  return r.finish();
}

}  // namespace navcal::drivers::formats
