#pragma once
// The fast shared reader of numeric columns of a comma-separated record (navcal
// CSV, a turntable raw record, any CSV with a header row): the file is mapped
// (or read whole when it cannot be), the columns asked for are picked out of
// each line with std::from_chars without building rows, and the lines are
// split over the threads given. `navcal analyze allan` reads through it.
//
//   CsvColumnFile f("static.csv");                      // throws CsvColumnError
//   CsvColumnFile::Request q;
//   q.numeric = {*f.column("time_s"), *f.column("gyro_z_dps")};
//   q.threads = 2;
//   const auto r = f.read(q);                           // r.numeric[1][k]: row k's gyro_z_dps
//
// Layout: the header is the first line that is neither blank nor a '#'
// comment (a UTF-8 byte-order mark is skipped); after it, blank and '#' lines
// are skipped, every other line must have the header's number of cells, and
// each requested cell must be a finite number (spaces or tabs around it and a
// leading '+' allowed). Lines end at "\n" or "\r\n".
// Errors name the file, the line and the column (CsvColumnError).
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace navcal::drivers::formats {

/// Bad input or an unreadable file; the message names the file (and the line and column).
class CsvColumnError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class CsvColumnFile {
 public:
  /// Maps `path` and reads its header. Throws CsvColumnError when the file
  /// cannot be read or has no header line.
  explicit CsvColumnFile(std::string path);
  ~CsvColumnFile();
  CsvColumnFile(const CsvColumnFile&) = delete;
  CsvColumnFile& operator=(const CsvColumnFile&) = delete;

  const std::string& path() const { return path_; }
  std::size_t size_bytes() const { return size_; }
  /// The header's cell names (spaces around them trimmed) and its 1-based line.
  const std::vector<std::string>& header() const { return header_; }
  std::uint64_t header_line() const { return header_line_; }
  /// Index of the first header cell named `name`; nullopt when there is none.
  std::optional<std::size_t> column(std::string_view name) const;

  struct Request {
    std::vector<std::size_t> numeric;  ///< column indices read as finite numbers
    /// A text column: when `text_value` is set, only the rows where it equals that
    /// value are kept; its distinct values (of the kept rows) are reported.
    std::optional<std::size_t> text;
    std::optional<std::string> text_value;
    unsigned threads = 1;  ///< ≥ 1; the lines are cut into pieces shared over them
    /// Called from the calling thread with the bytes parsed so far and the total.
    std::function<void(std::size_t done, std::size_t total)> progress;
  };
  struct Result {
    std::vector<std::vector<double>> numeric;  ///< per requested column, one value per kept row
    /// Distinct values of the text column, in order of first appearance (at most
    /// 64 are kept: enough to say "several").
    std::vector<std::string> text_values;
    std::size_t rows() const { return numeric.empty() ? rows_without_numbers : numeric.front().size(); }
    std::size_t rows_without_numbers = 0;  ///< kept rows when no numeric column was asked for
  };
  /// Parses the lines after the header. Throws CsvColumnError for the first bad
  /// line (in file order, whatever the threads).
  Result read(const Request& request) const;

  /// The 1-based line of kept row `row` under `request` (a rescan: for messages).
  std::uint64_t line_of_row(const Request& request, std::size_t row) const;

  /// Releases the mapped pages (the file stays readable; they are read again when
  /// touched): after read(), so that they and the result are not held together.
  void release_pages() const;

 private:
  std::string path_;
  const char* data_ = nullptr;
  std::size_t size_ = 0;
  bool mapped_ = false;
  std::string owned_;  ///< the bytes when the file could not be mapped
  std::size_t body_ = 0;  ///< offset of the first line after the header
  std::vector<std::string> header_;
  std::uint64_t header_line_ = 0;
};

}  // namespace navcal::drivers::formats
