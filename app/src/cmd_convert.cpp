// navcal convert: any supported record format → navcal CSV, one row per epoch
// (the record reader merges the sentences of one epoch, e.g. GGA + RMC).
// Navigation records get the truth.csv columns the record carries and the
// terminal's solution type (`solution`) when it has one; IMU records
// gps_week, gps_tow_s, gyro_x_dps … accel_z_mps2. Damaged lines make no row and
// are counted on stderr.
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "cli.hpp"
#include "cli_output.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"

namespace navcal::cli {

namespace {

/// Splits at commas (rows written by navcal_csv have no quoting).
std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  for (std::size_t b = 0;;) {
    const std::size_t c = line.find(',', b);
    out.push_back(line.substr(b, c == std::string_view::npos ? std::string_view::npos : c - b));
    if (c == std::string_view::npos) return out;
    b = c + 1;
  }
}

/// Writes header + rows keeping only the columns some row fills (the time
/// columns always): a format without velocity gets no empty velocity columns.
void write_carried_columns(std::ostream& os, std::string_view header, const std::string& rows) {
  const auto names = split(header);
  std::vector<bool> keep(names.size(), false);
  keep[0] = keep[1] = true;
  std::size_t pos = 0;
  while (pos < rows.size()) {
    const std::size_t end = rows.find('\n', pos);
    const auto cells = split(std::string_view(rows).substr(pos, end - pos));
    for (std::size_t i = 0; i < cells.size() && i < keep.size(); ++i) keep[i] = keep[i] || !cells[i].empty();
    pos = end + 1;
  }
  std::string out;
  out.reserve(rows.size() + header.size() + 1);
  auto emit = [&](const std::vector<std::string_view>& cells) {
    bool first = true;
    for (std::size_t i = 0; i < cells.size() && i < keep.size(); ++i) {
      if (!keep[i]) continue;
      if (!first) out += ',';
      out += cells[i];
      first = false;
    }
    out += '\n';
  };
  emit(names);
  pos = 0;
  while (pos < rows.size()) {
    const std::size_t end = rows.find('\n', pos);
    emit(split(std::string_view(rows).substr(pos, end - pos)));
    pos = end + 1;
  }
  os.write(out.data(), static_cast<std::streamsize>(out.size()));
}

}  // namespace

int cmd_convert(int argc, char** argv) {
  // Positional IN OUT among the options.
  std::vector<std::string> positional;
  std::vector<char*> opts{argv[0], argv[1]};
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--", 0) == 0) {
      opts.push_back(argv[i]);
      const bool takes_value = a.find('=') == std::string::npos && a != "--json";
      if (takes_value && i + 1 < argc) opts.push_back(argv[++i]);
    } else {
      positional.push_back(a);
    }
  }
  auto f = parse_flags(static_cast<int>(opts.size()), opts.data(), 2, {"--from", "--to", "--imu-out", "--sbg-week", "--leap-seconds", "--gpfpd-status"}, {});
  if (positional.size() != 2) throw UsageError("usage: navcal convert --from auto --to csv IN OUT");
  const auto from = f.count("--from") ? parse_format_flag("--from", f["--from"]) : drivers::formats::Format::Auto;
  const std::string to = f.count("--to") ? f["--to"] : "csv";
  if (to != "csv") throw UsageError("--to: unknown output format '" + to + "' (navcal writes csv)");
  drivers::formats::ReadOptions ro;
  if (f.count("--sbg-week")) ro.sbg_gps_week = static_cast<long>(parse_double("--sbg-week", f["--sbg-week"]));
  if (f.count("--leap-seconds")) ro.leap_seconds = static_cast<int>(parse_double("--leap-seconds", f["--leap-seconds"]));
  if (f.count("--gpfpd-status")) apply_gpfpd_status_flag("--gpfpd-status", f["--gpfpd-status"], ro.gpfpd_status);

  const std::string& in = positional[0];
  const std::string& out_path = positional[1];
  const drivers::formats::ParsedRecord r = read_record_file(in, from, ro);
  if (r.nav.empty() && r.imu.empty())
    throw InputError(in + ": no epoch could be read as " + std::string(drivers::formats::to_string(r.format)) + "\n" + r.summary());

  auto write = [&](const std::string& path, bool nav) {
    std::string rows;
    try {
      if (nav) {
        rows.reserve(r.nav.size() * 120);
        for (const auto& e : r.nav) drivers::formats::append_nav_csv_row(rows, e, true);
      } else {
        rows.reserve(r.imu.size() * 110);
        for (const auto& s : r.imu) drivers::formats::append_imu_csv_row(rows, s);
      }
    } catch (const std::invalid_argument& e) {
      throw InputError(in + ": " + e.what());
    }
    std::ofstream os(path, std::ios::binary | std::ios::trunc);
    if (!os) throw InputError("cannot write " + path);
    write_carried_columns(os, nav ? drivers::formats::kNavCsvSolutionHeader : drivers::formats::kImuCsvHeader, rows);
    os.close();
    if (!os) throw InputError("error while writing " + path);
  };

  const bool nav = !r.nav.empty();
  write(out_path, nav);
  std::cerr << "navcal: " << in << " (" << drivers::formats::to_string(r.format) << ") → " << out_path << ": "
            << (nav ? r.nav.size() : r.imu.size()) << (nav ? " navigation epochs" : " IMU samples");
  if (nav && !r.imu.empty()) {
    if (f.count("--imu-out")) {
      write(f["--imu-out"], false);
      std::cerr << "; " << r.imu.size() << " IMU samples → " << f["--imu-out"];
    } else {
      std::cerr << "; " << r.imu.size() << " IMU samples not written (give --imu-out FILE)";
    }
  }
  std::cerr << "; " << r.stats.rejected_total() << " damaged lines rejected" << std::endl;
  if (r.stats.rejected_total() > 0) std::cerr << r.summary() << std::endl;
  return 0;
}

}  // namespace navcal::cli
