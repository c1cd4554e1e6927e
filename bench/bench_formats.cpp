// Parser throughput on generated records (target: ≥ 500 MB/s per core for
// every reader), and the shared column reader beside the record reader. Bytes processed are the input bytes, so the reported
// bytes_per_second is the parse rate.
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/csv_columns.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/formats/novatel.hpp"
#include "navcal/drivers/formats/record_reader.hpp"

namespace {

using namespace navcal;
using namespace navcal::drivers::formats;

constexpr std::size_t kEpochs = 100'000;

// A plausible 100 Hz drive: slowly turning, moving north-east.
std::vector<core::NavEpoch> trajectory() {
  std::vector<core::NavEpoch> v(kEpochs);
  for (std::size_t i = 0; i < kEpochs; ++i) {
    const double s = static_cast<double>(i) * 0.01;
    core::NavEpoch& e = v[i];
    e.t = (2168LL * 604800 + 370484) * core::kNsPerSecond + static_cast<std::int64_t>(i) * 10'000'000;
    e.lat_rad = core::deg_to_rad(28.17868576 + 1e-6 * s);
    e.lon_rad = core::deg_to_rad(112.94064199 + 1e-6 * s);
    e.height_m = 36.06 + 0.1 * std::sin(s);
    e.v_enu_mps = {10.0 * std::sin(0.01 * s), 10.0 * std::cos(0.01 * s), 0.01 * std::cos(s)};
    e.heading_rad = std::fmod(0.01 * s, 2 * core::kPi);
    e.pitch_rad = core::deg_to_rad(0.452 * std::sin(s));
    e.roll_rad = core::deg_to_rad(0.079 * std::cos(s));
    e.satellites = 11;
  }
  return v;
}

const std::string& gpfpd_text() {
  static const std::string text = [] {
    std::string s;
    for (const auto& e : trajectory()) s += format_gpfpd(e, 0x05, 0.974, 10);
    return s;
  }();
  return text;
}

const std::string& nav_csv_text() {
  static const std::string text = [] {
    std::ostringstream os;
    write_nav_csv(os, trajectory());
    return os.str();
  }();
  return text;
}

const std::string& imu_csv_text() {
  static const std::string text = [] {
    std::vector<core::ImuSample> v(kEpochs);
    for (std::size_t i = 0; i < kEpochs; ++i) {
      v[i].device_time_ns = (2168LL * 604800 + 370484) * core::kNsPerSecond + static_cast<std::int64_t>(i) * 5'000'000;
      v[i].gyro_radps = {1e-5 * std::sin(0.1 * static_cast<double>(i)), -2e-5, 7.29e-5};
      v[i].accel_mps2 = {0.01, -0.02 * std::cos(0.1 * static_cast<double>(i)), 9.79};
    }
    std::ostringstream os;
    write_imu_csv(os, v);
    return os.str();
  }();
  return text;
}

const std::string& nmea_text() {
  static const std::string text = [] {
    std::string s;
    const auto traj = trajectory();
    for (std::size_t i = 0; i < traj.size(); ++i) {
      const UtcTime u = utc_from_gps_time(traj[i].t);
      const std::int64_t cs = u.ns_of_day / 10'000'000;
      char tod[16];
      std::snprintf(tod, sizeof tod, "%02lld%02lld%02lld.%02lld", static_cast<long long>(cs / 360000),
                    static_cast<long long>(cs / 6000 % 60), static_cast<long long>(cs / 100 % 60),
                    static_cast<long long>(cs % 100));
      const double lat = core::rad_to_deg(traj[i].lat_rad), lon = core::rad_to_deg(traj[i].lon_rad);
      char body[200];
      std::snprintf(body, sizeof body, "GNGGA,%s,%02d%011.8f,N,%03d%011.8f,E,4,24,0.6,%.3f,M,-16.800,M,1.0,0001", tod,
                    static_cast<int>(lat), (lat - std::floor(lat)) * 60, static_cast<int>(lon),
                    (lon - std::floor(lon)) * 60, traj[i].height_m + 16.8);
      s += nmea_frame(body);
      std::snprintf(body, sizeof body, "GNRMC,%s,A,%02d%011.8f,N,%03d%011.8f,E,19.438,45.0,%02d%02d%02d,,,R", tod,
                    static_cast<int>(lat), (lat - std::floor(lat)) * 60, static_cast<int>(lon),
                    (lon - std::floor(lon)) * 60, u.date.day, u.date.month, u.date.year % 100);
      s += nmea_frame(body);
      std::snprintf(body, sizeof body, "GNHDT,%.3f,T", core::rad_to_deg(traj[i].heading_rad));
      s += nmea_frame(body);
    }
    return s;
  }();
  return text;
}

const std::string& inspvax_text() {
  static const std::string text = [] {
    std::string s;
    const auto traj = trajectory();
    for (const auto& e : traj) {
      const auto wt = core::week_tow_from_gps_time(e.t);
      char body[512];
      std::snprintf(body, sizeof body,
                    "INSPVAXA,COM1,0,73.5,FINESTEERING,%d,%.3f,00000040,4e77,43562;INS_SOLUTION_GOOD,INS_RTKFIXED,%.11f,%.11f,"
                    "%.4f,-16.9000,%.4f,%.4f,%.4f,%.9f,%.9f,%.9f,0.0128,0.0108,0.0210,0.0130,0.0118,0.0121,0.012,0.012,0.045,3,0",
                    wt.week, wt.tow_s, core::rad_to_deg(e.lat_rad), core::rad_to_deg(e.lon_rad), e.height_m + 16.9,
                    e.v_enu_mps.y(), e.v_enu_mps.x(), e.v_enu_mps.z(), core::rad_to_deg(e.roll_rad),
                    core::rad_to_deg(e.pitch_rad), core::rad_to_deg(e.heading_rad));
      s += novatel_frame(body);
    }
    return s;
  }();
  return text;
}

void run_reader(benchmark::State& state, const std::string& text, Format format, std::size_t expect_nav, std::size_t expect_imu) {
  for (auto _ : state) {
    ParsedRecord r = read_record(text, format);
    if (r.nav.size() != expect_nav || r.imu.size() != expect_imu) {
      state.SkipWithError(("unexpected record count; " + r.summary()).c_str());
      return;
    }
    benchmark::DoNotOptimize(r.nav.data());
    benchmark::DoNotOptimize(r.imu.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(text.size()));
  state.counters["lines/s"] = benchmark::Counter(static_cast<double>(state.iterations()) * static_cast<double>(expect_nav + expect_imu),
                                                 benchmark::Counter::kIsRate);
}

void BM_ReadGpfpd(benchmark::State& state) { run_reader(state, gpfpd_text(), Format::Gpfpd, kEpochs, 0); }
void BM_ReadGpfpdAuto(benchmark::State& state) { run_reader(state, gpfpd_text(), Format::Auto, kEpochs, 0); }
void BM_ReadNavCsv(benchmark::State& state) { run_reader(state, nav_csv_text(), Format::Csv, kEpochs, 0); }
void BM_ReadImuCsv(benchmark::State& state) { run_reader(state, imu_csv_text(), Format::Csv, 0, kEpochs); }
void BM_ReadNmeaGgaRmcHdt(benchmark::State& state) { run_reader(state, nmea_text(), Format::Nmea, kEpochs, 0); }
void BM_ReadInspvax(benchmark::State& state) { run_reader(state, inspvax_text(), Format::Inspvax, kEpochs, 0); }

void BM_WriteNavCsv(benchmark::State& state) {
  const auto traj = trajectory();
  std::string out;
  out.reserve(nav_csv_text().size() + 1024);
  for (auto _ : state) {
    out.clear();
    for (const auto& e : traj) append_nav_csv_row(out, e);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(out.size()));
}

/// The shared column reader (csv_columns.hpp) on the navigation CSV, every
/// column, on `threads`, measured side by side with the record reader on the
/// same bytes in the same iteration: counters column_MBps, record_MBps and
/// their ratio.
void column_reader_vs_record_reader(benchmark::State& state, unsigned threads) {
  const std::string& text = nav_csv_text();
  const std::string path = (std::filesystem::temp_directory_path() / ("navcal-bench-nav-" + std::to_string(::getpid()) + ".csv")).string();
  std::ofstream(path, std::ios::binary) << text;
  const CsvColumnFile file(path);
  std::filesystem::remove(path);  // the mapping keeps it
  CsvColumnFile::Request q;
  for (std::size_t i = 0; i < file.header().size(); ++i) q.numeric.push_back(i);
  q.threads = threads;
  double column_s = 0, record_s = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto c = file.read(q);
    const auto t1 = std::chrono::steady_clock::now();
    const ParsedRecord r = read_record(text, Format::Csv);
    const auto t2 = std::chrono::steady_clock::now();
    if (c.rows() != kEpochs || r.nav.size() != kEpochs) {
      state.SkipWithError("unexpected row count");
      return;
    }
    benchmark::DoNotOptimize(c.numeric.data());
    benchmark::DoNotOptimize(r.nav.data());
    column_s += std::chrono::duration<double>(t1 - t0).count();
    record_s += std::chrono::duration<double>(t2 - t1).count();
  }
  const double bytes = static_cast<double>(state.iterations()) * static_cast<double>(text.size());
  state.counters["column_MBps"] = bytes / column_s / 1e6;
  state.counters["record_MBps"] = bytes / record_s / 1e6;
  state.counters["column/record"] = record_s / column_s;
}
void BM_ColumnReaderVsRecordReaderNavCsv(benchmark::State& state) { column_reader_vs_record_reader(state, 1); }
void BM_ColumnReaderVsRecordReaderNavCsv2Threads(benchmark::State& state) { column_reader_vs_record_reader(state, 2); }

}  // namespace

BENCHMARK(BM_ColumnReaderVsRecordReaderNavCsv)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ColumnReaderVsRecordReaderNavCsv2Threads)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadGpfpd)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadGpfpdAuto)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadNavCsv)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadImuCsv)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadNmeaGgaRmcHdt)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadInspvax)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WriteNavCsv)->Unit(benchmark::kMillisecond);
