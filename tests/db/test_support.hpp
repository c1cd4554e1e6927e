#pragma once
// A database file per test, in a directory named after the test (and the
// process, since ctest may run tests of this binary in parallel).
#include <gtest/gtest.h>
#include <sodium.h>
#include <unistd.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "navcal/core/imu_sample.hpp"
#include "navcal/db/database.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db::test {

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "." + info->name();
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    path_ = std::filesystem::path(NAVCAL_DB_TEST_TMP) / (name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

/// A fresh file database per test.
class DbTest : public ::testing::Test {
 protected:
  std::shared_ptr<Database> reopen() {
    db.reset();
    db = Database::open(path);
    return db;
  }
  TempDir dir;
  std::string path = dir.file("navcal.db");
  std::shared_ptr<Database> db = Database::open(path);
};

inline std::int64_t scalar(Database& db, const std::string& sql) {
  auto st = db.prepare(sql);
  EXPECT_TRUE(st.step()) << sql;
  return st.col_int(0);
}

/// n samples from device time t0_ns, dt_ns apart, with values that exercise the
/// encoding: negative numbers, fractions that are not exact in decimal, -0.0,
/// subnormals, infinities, and NaN temperatures (sensor absent).
inline std::vector<core::ImuSample> make_block(core::GpsTimeNs t0_ns, int n, std::int64_t dt_ns = 10'000'000,
                                               int salt = 0) {
  std::vector<core::ImuSample> v;
  for (int i = 0; i < n; ++i) {
    core::ImuSample s;
    s.device_time_ns = t0_ns + i * dt_ns;
    s.host_steady_ns = 123'456'789'000 + i * dt_ns + salt;
    s.host_system_ns = 1'700'000'000'000'000'000 + i * dt_ns - salt;
    const double x = (i + 1) * 0.1 + salt * 1e-3;
    s.gyro_radps = {x * 7.292115e-5, -x / 3.0, std::sqrt(2.0) * x};
    s.accel_mps2 = {-9.80665 + x * 1e-9, x * 1e-12, 9.7803253359 * x};
    s.temperature_c = 25.0 + x / 7.0;
    if (i % 5 == 1) s.temperature_c = std::numeric_limits<double>::quiet_NaN();
    if (i % 7 == 2) s.gyro_radps.x() = -0.0;
    if (i % 11 == 3) s.accel_mps2.y() = std::numeric_limits<double>::denorm_min();
    if (i % 13 == 4) s.gyro_radps.z() = -std::numeric_limits<double>::infinity();
    v.push_back(s);
  }
  return v;
}

inline bool same_bits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

inline ::testing::AssertionResult bit_equal(const core::ImuSample& a, const core::ImuSample& b) {
  bool ok = a.device_time_ns == b.device_time_ns && a.host_steady_ns == b.host_steady_ns &&
            a.host_system_ns == b.host_system_ns && same_bits(a.temperature_c, b.temperature_c);
  for (int k = 0; k < 3; ++k) {
    ok = ok && same_bits(a.gyro_radps[k], b.gyro_radps[k]) && same_bits(a.accel_mps2[k], b.accel_mps2[k]);
  }
  if (ok) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "samples at device time " << a.device_time_ns << " / " << b.device_time_ns
                                       << " differ";
}

inline std::string hex(const unsigned char* p, std::size_t n) {
  std::vector<char> buf(2 * n + 1);
  sodium_bin2hex(buf.data(), buf.size(), p, n);
  return std::string(buf.data());
}

/// An unanswered pass/fail prompt of a job.
inline PromptRow prompt_row(std::int64_t job, const std::string& id, const std::string& text) {
  PromptRow p;
  p.job_id = job;
  p.id = id;
  p.text = text;
  p.choices_json = R"(["pass","fail"])";
  return p;
}

}  // namespace navcal::db::test
