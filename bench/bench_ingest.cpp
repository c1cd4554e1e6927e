// Raw-sample ingest into SQLite, side by side in one run (the lab-service
// target: the record store at least half the rate of plain prepared inserts
// in one transaction):
//  - BM_RecordStoreIngest: SampleStore::append_imu as a job records, blocks of
//    1000 samples (the Recorder's block), each block its own transaction, on a
//    file database with navcal's settings (WAL, synchronous=FULL);
//  - BM_PlainPreparedInserts: one row per sample (time tags, gyro, accel,
//    temperature) through one prepared INSERT, all in one transaction, on a
//    file database with the same settings.
// items_per_second is samples per second; bench/ingest_ratio.sh prints the ratio.
#include <benchmark/benchmark.h>
#include <sqlite3.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "navcal/core/imu_sample.hpp"
#include "navcal/db/database.hpp"
#include "navcal/db/repositories.hpp"

namespace {

constexpr int kSamples = 200'000;

std::vector<navcal::core::ImuSample> samples() {
  std::vector<navcal::core::ImuSample> v(kSamples);
  for (int i = 0; i < kSamples; ++i) {
    auto& s = v[static_cast<std::size_t>(i)];
    s.device_time_ns = 1'400'000'000'000'000'000 + static_cast<std::int64_t>(i) * 5'000'000;
    s.host_steady_ns = i;
    s.host_system_ns = i;
    s.gyro_radps = {1e-5 * i, 2e-5, -3e-5};
    s.accel_mps2 = {0.01, -0.02, 9.80665};
    s.temperature_c = 25.0;
  }
  return v;
}

std::filesystem::path fresh(const char* tag) {
  const auto p = std::filesystem::temp_directory_path() / ("navcal-bench-" + std::string(tag) + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

void BM_RecordStoreIngest(benchmark::State& state) {
  const auto data = samples();
  const auto dir = fresh("store");
  int round = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const auto path = (dir / ("r" + std::to_string(round++) + ".db")).string();
    auto db = navcal::db::Database::open(path);
    const auto job = navcal::db::JobRepository(db).create("bench", "{}", "bench");
    navcal::db::SampleStore store(db);
    state.ResumeTiming();
    for (std::size_t i = 0; i < data.size(); i += 1000)
      store.append_imu(job, "terminal.imu", std::span(data).subspan(i, std::min<std::size_t>(1000, data.size() - i)));
  }
  state.SetItemsProcessed(state.iterations() * kSamples);
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_RecordStoreIngest)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_PlainPreparedInserts(benchmark::State& state) {
  const auto data = samples();
  const auto dir = fresh("plain");
  int round = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const auto path = (dir / ("r" + std::to_string(round++) + ".db")).string();
    sqlite3* h = nullptr;
    sqlite3_open(path.c_str(), &h);
    sqlite3_exec(h, "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;", nullptr, nullptr, nullptr);
    sqlite3_exec(h,
                 "CREATE TABLE s (t INTEGER, hs INTEGER, hy INTEGER, gx REAL, gy REAL, gz REAL, ax REAL, ay REAL, az REAL,"
                 " temp REAL)",
                 nullptr, nullptr, nullptr);
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(h, "INSERT INTO s VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", -1, &st, nullptr);
    state.ResumeTiming();
    sqlite3_exec(h, "BEGIN", nullptr, nullptr, nullptr);
    for (const auto& s : data) {
      sqlite3_bind_int64(st, 1, s.device_time_ns);
      sqlite3_bind_int64(st, 2, s.host_steady_ns);
      sqlite3_bind_int64(st, 3, s.host_system_ns);
      for (int k = 0; k < 3; ++k) sqlite3_bind_double(st, 4 + k, s.gyro_radps[k]);
      for (int k = 0; k < 3; ++k) sqlite3_bind_double(st, 7 + k, s.accel_mps2[k]);
      sqlite3_bind_double(st, 10, s.temperature_c);
      sqlite3_step(st);
      sqlite3_reset(st);
    }
    sqlite3_exec(h, "COMMIT", nullptr, nullptr, nullptr);
    state.PauseTiming();
    sqlite3_finalize(st);
    sqlite3_close(h);
    state.ResumeTiming();
  }
  state.SetItemsProcessed(state.iterations() * kSamples);
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_PlainPreparedInserts)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
