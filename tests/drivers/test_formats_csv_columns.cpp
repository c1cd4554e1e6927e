// The fast column reader (csv_columns.hpp): columns picked by name, the same
// values and the same first error on any number of threads, lines named.
#include <gtest/gtest.h>
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <random>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "navcal/drivers/formats/csv_columns.hpp"

using namespace navcal::drivers::formats;
namespace fs = std::filesystem;

namespace {

class CsvColumns : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() /
          ("navcal-csvcol-" + std::to_string(::getpid()) + "-" +
           std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
    fs::create_directories(dir);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  std::string write(const std::string& name, const std::string& text) {
    const std::string p = (dir / name).string();
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  fs::path dir;
};

/// `rows` lines of "time_s,step,gyro_z_dps,accel_z_mps2" (steps a then b).
std::string big_record(std::size_t rows) {
  std::string s = "time_s,step,gyro_z_dps,accel_z_mps2\n";
  char buf[128];
  for (std::size_t i = 0; i < rows; ++i) {
    std::snprintf(buf, sizeof buf, "%.4f,%s,%.9f,%.6f\n", 0.0005 * static_cast<double>(i), i < rows / 2 ? "a" : "b",
                  1e-3 * static_cast<double>(i % 977) - 0.4, 9.8 + 1e-6 * static_cast<double>(i % 13));
    s += buf;
  }
  return s;
}

// Guards the layout rules: header after comments and a BOM, columns by name in
// any order, blank and comment lines skipped, CRLF, spaces and '+' around numbers.
TEST_F(CsvColumns, PicksColumnsByName) {
  const std::string p = write("a.csv",
                              "\xEF\xBB\xBF# a comment\n\n gyro_z_dps , time_s,step\r\n"
                              "+1.5, 0.0 ,s1\r\n# mid comment\n   \n-2e-3,0.5,s1\n3,1.0,s1");
  const CsvColumnFile f(p);
  EXPECT_EQ(f.header_line(), 3u);
  ASSERT_EQ(f.header().size(), 3u);
  EXPECT_EQ(f.column("time_s"), 1u);
  EXPECT_EQ(f.column("gyro_z_dps"), 0u);
  EXPECT_FALSE(f.column("gyro_x_dps"));
  CsvColumnFile::Request q;
  q.numeric = {*f.column("time_s"), *f.column("gyro_z_dps")};
  q.text = f.column("step");
  const auto r = f.read(q);
  ASSERT_EQ(r.rows(), 3u);
  EXPECT_EQ(r.numeric[0], (std::vector<double>{0.0, 0.5, 1.0}));
  EXPECT_EQ(r.numeric[1], (std::vector<double>{1.5, -2e-3, 3.0}));
  EXPECT_EQ(r.text_values, (std::vector<std::string>{"s1"}));
  EXPECT_EQ(f.line_of_row(q, 0), 4u);
  EXPECT_EQ(f.line_of_row(q, 2), 8u);
}

// Guards the parallel read: 400 000 rows (several pieces) give the same values
// on 1, 2 and 3 threads, the step filter keeps its rows, and progress reaches the end.
TEST_F(CsvColumns, SameOnAnyThreadCount) {
  const std::size_t n = 400'000;
  const std::string p = write("big.csv", big_record(n));
  const CsvColumnFile f(p);
  CsvColumnFile::Request q;
  q.numeric = {*f.column("gyro_z_dps"), *f.column("time_s")};
  q.text = f.column("step");
  std::vector<std::vector<double>> first;
  for (unsigned threads : {1u, 2u, 3u}) {
    q.threads = threads;
    std::size_t last_done = 0;
    q.progress = [&](std::size_t done, std::size_t total) {
      EXPECT_GE(done, last_done);
      last_done = done;
      EXPECT_EQ(total, f.size_bytes());
    };
    const auto r = f.read(q);
    ASSERT_EQ(r.rows(), n);
    EXPECT_EQ(last_done, f.size_bytes());
    EXPECT_EQ(r.text_values, (std::vector<std::string>{"a", "b"}));
    if (first.empty()) first = r.numeric;
    else EXPECT_EQ(r.numeric, first) << threads;
  }
  EXPECT_NEAR(first[0][977 + 5], 1e-3 * 5 - 0.4, 1e-12);
  EXPECT_DOUBLE_EQ(first[1][n - 1], 0.0005 * static_cast<double>(n - 1));
  q.progress = nullptr;
  q.text_value = "b";
  q.threads = 2;
  const auto b = f.read(q);
  ASSERT_EQ(b.rows(), n - n / 2);
  EXPECT_DOUBLE_EQ(b.numeric[1][0], 0.0005 * static_cast<double>(n / 2));
  EXPECT_EQ(f.line_of_row(q, 0), 2u + n / 2);
}

// Guards the messages: the file, the line and the column of the first bad line
// in file order, whatever the threads; a wrong cell count; a missing file.
TEST_F(CsvColumns, ErrorsNameFileLineAndColumn) {
  std::string text = big_record(300'000);
  // Damage two lines far apart; the first (line 100 002) must be reported.
  auto damage = [&](std::size_t line, const std::string& with) {
    std::size_t pos = 0;
    for (std::size_t l = 1; l < line; ++l) pos = text.find('\n', pos) + 1;
    const std::size_t end = text.find('\n', pos);
    text.replace(pos, end - pos, with);
  };
  damage(250'001, "1.0,a,x,9.8");
  damage(100'002, "1.0,a,0.5z,9.8");
  const std::string p = write("bad.csv", text);
  const CsvColumnFile f(p);
  CsvColumnFile::Request q;
  q.numeric = {*f.column("gyro_z_dps")};
  for (unsigned threads : {1u, 2u}) {
    q.threads = threads;
    try {
      f.read(q);
      FAIL() << "accepted";
    } catch (const CsvColumnError& e) {
      EXPECT_EQ(std::string(e.what()), p + ": line 100002, column gyro_z_dps: '0.5z' is not a finite number");
    }
  }
  // A column not asked for is not checked.
  q.numeric = {*f.column("accel_z_mps2")};
  EXPECT_EQ(f.read(q).rows(), 300'000u);

  const CsvColumnFile g(write("cells.csv", "time_s,v\n0,1\n1,2,3\n"));
  q.numeric = {1};
  try {
    g.read(q);
    FAIL() << "accepted";
  } catch (const CsvColumnError& e) {
    EXPECT_NE(std::string(e.what()).find("line 3, 3 cells, the header has 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(CsvColumnFile((dir / "none.csv").string()), CsvColumnError);
  EXPECT_THROW(CsvColumnFile(write("empty.csv", "# only a comment\n\n")), CsvColumnError);
}

// Guards the number conversion: every value is the correctly rounded double
// std::from_chars gives, bit for bit, over the forms CSV writers use (fixed,
// %.17g, exponents, long digit strings beyond the fast path, signs, zeros).
TEST_F(CsvColumns, NumbersAreCorrectlyRounded) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> ex(-30, 30);
  const char* formats[] = {"%.9f", "%.17g", "%.4e", "%.12f", "%.0f", "%.25f", "%+.6f", "%.3E"};
  std::string text = "v\n";
  std::vector<std::string> cells;
  char buf[128];
  for (int i = 0; i < 200'000; ++i) {
    const double x = u(rng) * std::pow(10.0, ex(rng));
    std::snprintf(buf, sizeof buf, formats[i % 8], x);
    cells.emplace_back(buf);
  }
  for (const char* c : {"0", "-0", "0.0", "1e22", "1e23", "9007199254740993", "12345678901234567890123", "0.1",
                        "123456789012345678e-5", ".5", "5.", "1E-22", "4.9e-324", "+3.25"})
    cells.emplace_back(c);
  for (const auto& c : cells) text += c + "\n";
  const CsvColumnFile f(write("n.csv", text));
  CsvColumnFile::Request q;
  q.numeric = {0};
  q.threads = 2;
  const auto r = f.read(q);
  ASSERT_EQ(r.rows(), cells.size());
  int wrong = 0;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    std::string_view c = cells[i];
    if (c.front() == '+') c.remove_prefix(1);
    double want = 0;
    std::from_chars(c.data(), c.data() + c.size(), want);
    if (std::memcmp(&want, &r.numeric[0][i], sizeof want) != 0 && wrong++ < 5)
      ADD_FAILURE() << cells[i] << ": " << r.numeric[0][i] << " != " << want;
  }
  EXPECT_EQ(wrong, 0);
}

}  // namespace
