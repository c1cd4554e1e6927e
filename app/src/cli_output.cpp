#include "cli_output.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

#include "cli.hpp"
#include "navcal/core/uncertainty.hpp"

namespace navcal::cli {

Progress::Progress(std::string what, std::size_t total, std::size_t quiet_below)
    : what_(std::move(what)), total_(total), tty_(::isatty(::fileno(stderr)) == 1) {
  active_ = total_ > 0 && (tty_ || total_ >= quiet_below);
}

Progress::~Progress() {
  if (tty_ && active_ && last_ >= 0 && !finished_) std::cerr << std::endl;
}

void Progress::update(std::size_t done) {
  if (!active_ || finished_) return;
  const int pct = static_cast<int>(100.0 * static_cast<double>(std::min(done, total_)) / static_cast<double>(total_));
  if (tty_) {
    if (pct == last_) return;
    last_ = pct;
    std::cerr << '\r' << what_ << ": " << pct << " %" << std::flush;
  } else {
    const int quarter = pct / 25;
    if (quarter <= last_ / 25 && last_ >= 0) return;
    if (pct < 25) return;
    last_ = pct;
    std::cerr << what_ << ": " << quarter * 25 << " %" << std::endl;
  }
}

void Progress::finish() {
  if (!active_ || finished_) return;
  update(total_);
  if (tty_) std::cerr << std::endl;
  finished_ = true;
}

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json value_u_k(double value, double U, double k) {
  return {{"value", num(value)}, {"U", num(U)}, {"k", num(k)}};
}

std::string plain(double v, int significant) {
  if (!std::isfinite(v)) return "—";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", significant, v);
  return buf;
}

std::string with_uncertainty(double value, double U, double k) {
  if (!std::isfinite(value)) return "—";
  if (!(std::isfinite(U) && U > 0)) return plain(value, 7) + " (U not stated)";
  const core::RoundedResult r = core::round_for_report(value, U);
  char buf[128];
  const int d = std::max(0, r.decimals);
  std::snprintf(buf, sizeof buf, "%.*f ± %.*f (k = %.2f)", d, r.value, d, r.U, k);
  return buf;
}

std::string Table::str() const {
  std::size_t cols = header_.size();
  for (const auto& r : rows_) cols = std::max(cols, r.size());
  std::vector<std::size_t> width(cols, 0);
  // Width in code points, so "±" and "°" do not shift the columns.
  auto len = [](const std::string& s) {
    std::size_t n = 0;
    for (unsigned char c : s) n += (c & 0xC0) != 0x80;
    return n;
  };
  auto measure = [&](const std::vector<std::string>& r) {
    for (std::size_t i = 0; i < r.size(); ++i) width[i] = std::max(width[i], len(r[i]));
  };
  measure(header_);
  for (const auto& r : rows_) measure(r);
  std::ostringstream os;
  auto put = [&](const std::vector<std::string>& r) {
    for (std::size_t i = 0; i < r.size(); ++i) {
      os << r[i];
      if (i + 1 < r.size()) os << std::string(width[i] - len(r[i]) + 2, ' ');
    }
    os << '\n';
  };
  if (!header_.empty()) {
    put(header_);
    std::size_t total = 0;
    for (std::size_t i = 0; i < cols; ++i) total += width[i] + (i + 1 < cols ? 2 : 0);
    os << std::string(total, '-') << '\n';
  }
  for (const auto& r : rows_) put(r);
  return os.str();
}

drivers::formats::ParsedRecord read_record_file(const std::string& path, drivers::formats::Format format,
                                                const drivers::formats::ReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read " + path);
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::size_t>(std::max<std::streamoff>(0, in.tellg()));
  in.seekg(0, std::ios::beg);
  drivers::formats::RecordReader reader(format, options);
  reader.expect_lines(size / 64 + 16);
  Progress progress("reading " + path, size, 50u << 20);
  std::string chunk(4u << 20, '\0');
  std::size_t done = 0;
  while (in) {
    in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    if (got == 0) break;
    reader.push(std::string_view(chunk.data(), got));
    done += got;
    progress.update(done);
  }
  if (in.bad()) throw InputError("error while reading " + path);
  progress.finish();
  drivers::formats::ParsedRecord r = reader.finish();
  if (!r.ok()) throw InputError(path + ": " + r.error);
  return r;
}

drivers::formats::Format parse_format_flag(const std::string& flag, const std::string& value) {
  const auto f = drivers::formats::parse_format(value);
  if (!f) throw UsageError(flag + ": unknown format '" + value + "' (use auto, gpfpd, inspvax, sbg, nmea or csv)");
  return *f;
}

std::vector<double> parse_double_list(const std::string& flag, const std::string& value) {
  std::vector<double> out;
  std::size_t b = 0;
  for (;;) {
    const std::size_t c = value.find(',', b);
    out.push_back(parse_double(flag, value.substr(b, c == std::string::npos ? std::string::npos : c - b)));
    if (c == std::string::npos) break;
    b = c + 1;
  }
  return out;
}

void apply_gpfpd_status_flag(const std::string& flag, const std::string& value, drivers::formats::GpfpdStatusMap& map) {
  std::size_t b = 0;
  for (;;) {
    const std::size_t e = value.find(',', b);
    const std::string entry = value.substr(b, e == std::string::npos ? std::string::npos : e - b);
    const std::size_t eq = entry.find('=');
    const std::string key = eq == std::string::npos ? "" : entry.substr(0, eq);
    const std::string name = eq == std::string::npos ? "" : entry.substr(eq + 1);
    int nibble = -1;
    if (key.size() == 1 && std::isxdigit(static_cast<unsigned char>(key[0])))
      nibble = std::stoi(key, nullptr, 16);
    const auto solution = core::parse_nav_solution(name);
    if (nibble < 0 || !solution)
      throw UsageError(flag + ": '" + entry + "' is not NIBBLE=SOLUTION (NIBBLE a hex digit 0…f; SOLUTION none, unknown, "
                       "inertial, single, dgnss, rtk-float or rtk-fixed), e.g. 2=inertial,b=rtk-fixed");
    map.by_low_nibble[static_cast<std::size_t>(nibble)] = *solution;
    if (e == std::string::npos) break;
    b = e + 1;
  }
}

}  // namespace navcal::cli
