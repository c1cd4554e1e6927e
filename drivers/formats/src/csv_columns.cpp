#include "navcal/drivers/formats/csv_columns.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <sstream>
#include <thread>

namespace navcal::drivers::formats {
namespace {

/// Bytes per piece of the parallel passes (a piece is cut at a line end).
constexpr std::size_t kPieceBytes = std::size_t{4} << 20;

bool blank_char(char c) { return c == ' ' || c == '\t' || c == '\r'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && blank_char(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank_char(s.back())) s.remove_suffix(1);
  return s;
}

/// End of the line starting at p (the '\n' or e).
const char* line_end(const char* p, const char* e) {
  const void* nl = std::memchr(p, '\n', static_cast<std::size_t>(e - p));
  return nl ? static_cast<const char*>(nl) : e;
}

/// A line that holds no row: blank (spaces, tabs) or a '#' comment.
bool skipped_line(const char* p, const char* le) {
  if (p < le && *p == '#') return true;
  while (p < le && blank_char(*p)) ++p;
  return p == le;
}

/// The text of cell `index` of the line [p, le) (the whole rest when it is the
/// last), untrimmed; empty when the line has fewer cells.
std::string_view cell_at(const char* p, const char* le, std::size_t index) {
  for (std::size_t i = 0; i < index; ++i) {
    const void* c = std::memchr(p, ',', static_cast<std::size_t>(le - p));
    if (!c) return {};
    p = static_cast<const char*>(c) + 1;
  }
  const void* c = std::memchr(p, ',', static_cast<std::size_t>(le - p));
  return std::string_view(p, static_cast<std::size_t>((c ? static_cast<const char*>(c) : le) - p));
}

/// Powers of ten exact in a double.
constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                             1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/// A finite number filling [b, e) but for blanks around it and a leading '+'.
/// The common CSV number (at most 19 significant digits, a mantissa below 2⁵³
/// and a decimal exponent within ±22) is converted by one exact-rounded
/// multiplication or division of exact operands (Clinger's fast path), which is
/// the correctly rounded value std::from_chars gives; anything else goes to
/// std::from_chars.
bool parse_number(const char* b, const char* e, double& v) {
  while (b < e && blank_char(*b)) ++b;
  while (e > b && blank_char(e[-1])) --e;
  if (b < e && *b == '+') ++b;
  if (b == e) return false;
  const char* p = b;
  const bool negative = *p == '-';
  if (negative) ++p;
  std::uint64_t m = 0;
  int significant = 0, exponent = 0;
  bool digits = false;
  for (; p < e && static_cast<unsigned>(*p - '0') < 10; ++p) {
    digits = true;
    if (m == 0 && *p == '0') continue;
    m = m * 10 + static_cast<unsigned>(*p - '0');
    ++significant;
  }
  if (p < e && *p == '.') {
    for (++p; p < e && static_cast<unsigned>(*p - '0') < 10; ++p) {
      digits = true;
      if (m == 0 && *p == '0') {
        --exponent;
        continue;
      }
      m = m * 10 + static_cast<unsigned>(*p - '0');
      ++significant;
      --exponent;
    }
  }
  bool fast = digits && significant <= 19;
  if (fast && p < e && (*p == 'e' || *p == 'E')) {
    const char* x = p + 1;
    const bool xneg = x < e && *x == '-';
    if (x < e && (*x == '-' || *x == '+')) ++x;
    int xv = 0;
    const char* x0 = x;
    for (; x < e && static_cast<unsigned>(*x - '0') < 10 && xv < 10000; ++x) xv = xv * 10 + (*x - '0');
    fast = x > x0 && x == e;
    exponent += xneg ? -xv : xv;
    p = x;
  }
  if (fast && p == e && m <= (std::uint64_t{1} << 53) && exponent >= -22 && exponent <= 22) {
    const double d = static_cast<double>(m);
    v = exponent < 0 ? d / kPow10[-exponent] : d * kPow10[exponent];
    if (negative) v = -v;
    return true;
  }
  const auto [ptr, ec] = std::from_chars(b, e, v, std::chars_format::general);
  return ec == std::errc() && ptr == e && std::isfinite(v);
}

/// Eight ASCII digits at p (little-endian load), or false.
bool eight_digits(const char* p, std::uint64_t& value) {
  std::uint64_t w;
  std::memcpy(&w, p, 8);
  if (((w & 0xF0F0F0F0F0F0F0F0ULL) | (((w + 0x0606060606060606ULL) & 0xF0F0F0F0F0F0F0F0ULL) >> 4)) !=
      0x3333333333333333ULL)
    return false;
  // fast_float's parse_eight_digits_unrolled (Lemire): pairs, then quads, then all.
  w -= 0x3030303030303030ULL;
  w = (w * 10) + (w >> 8);
  w = (((w & 0x000000FF000000FFULL) * (100 + (1000000ULL << 32))) +
       (((w >> 16) & 0x000000FF000000FFULL) * (1 + (10000ULL << 32)))) >>
      32;
  value = w;
  return true;
}

/// Digits from p on into m (at most 19 in all, counted in `digits`); returns the end.
/// (Locals, not the references, in the loops: a store through a reference may
/// alias the chars read, and would be reloaded at every digit.)
inline const char* digit_run(const char* p, const char* e, std::uint64_t& m_out, int& digits_out) {
  std::uint64_t m = m_out, eight = 0;
  int digits = digits_out;
  while (e - p >= 8 && digits <= 11 && eight_digits(p, eight)) {
    m = m * 100000000ULL + eight;
    digits += 8;
    p += 8;
  }
  for (; p < e && static_cast<unsigned>(*p - '0') < 10; ++p) {
    if (digits < 19) m = m * 10 + static_cast<unsigned>(*p - '0');
    ++digits;
  }
  m_out = m;
  digits_out = digits;
  return p;
}

/// The number of a cell starting at p (blanks and a '+' allowed around it),
/// read up to the cell's end: returns the position after it and its trailing
/// blanks (a ',' or '\n' or e when the cell is clean), or nullptr when the cell
/// does not start with a finite number. Clinger's fast path as parse_number.
inline const char* scan_number(const char* p, const char* e, double& v) {
  while (p < e && (*p == ' ' || *p == '\t')) ++p;
  if (p < e && *p == '+') ++p;
  const char* start = p;
  const bool negative = p < e && *p == '-';
  if (negative) ++p;
  std::uint64_t m = 0;
  int digits = 0, exponent = 0;
  const char* q = digit_run(p, e, m, digits);
  bool any = q > p;
  if (q < e && *q == '.') {
    const char* f = q + 1;
    const int before = digits;
    q = digit_run(f, e, m, digits);
    exponent -= std::min(digits, 19) - std::min(before, 19);
    any = any || q > f;
  }
  if (!any) return nullptr;
  bool fast = digits <= 19;
  if (q < e && (*q == 'e' || *q == 'E')) {
    const char* x = q + 1;
    const bool xneg = x < e && *x == '-';
    if (x < e && (*x == '-' || *x == '+')) ++x;
    int xv = 0;
    const char* x0 = x;
    for (; x < e && static_cast<unsigned>(*x - '0') < 10; ++x) xv = xv < 100000 ? xv * 10 + (*x - '0') : xv;
    if (x == x0) return nullptr;
    exponent += xneg ? -xv : xv;
    q = x;
  }
  if (fast && m <= (std::uint64_t{1} << 53) && exponent >= -22 && exponent <= 22) {
    const double d = static_cast<double>(m);
    v = exponent < 0 ? d / kPow10[-exponent] : d * kPow10[exponent];
    if (negative) v = -v;
  } else {
    const auto [ptr, ec] = std::from_chars(start, q, v, std::chars_format::general);
    if (ec != std::errc() || ptr != q || !std::isfinite(v)) return nullptr;
  }
  while (q < e && blank_char(*q)) ++q;
  return q;
}

/// Pieces of [begin, end), each ending at a line end.
std::vector<std::pair<std::size_t, std::size_t>> cut_pieces(const char* data, std::size_t begin, std::size_t end) {
  std::vector<std::pair<std::size_t, std::size_t>> pieces;
  std::size_t a = begin;
  while (a < end) {
    std::size_t b = std::min(end, a + kPieceBytes);
    if (b < end) b = static_cast<std::size_t>(line_end(data + b, data + end) - data) + (b < end ? 1 : 0);
    b = std::min(b, end);
    pieces.emplace_back(a, b);
    a = b;
  }
  return pieces;
}

/// Runs task(i) for i in [0, n) on `threads` threads (the caller's among them);
/// `after_own(i)` runs on the calling thread after each task it ran itself.
template <class Task, class AfterOwn>
void run_pieces(std::size_t n, unsigned threads, Task&& task, AfterOwn&& after_own) {
  std::atomic<std::size_t> next{0};
  std::vector<std::exception_ptr> errors(threads);
  auto worker = [&](unsigned w) {
    try {
      for (std::size_t i = next++; i < n; i = next++) {
        task(i);
        if (w == 0) after_own(i);
      }
    } catch (...) {
      errors[w] = std::current_exception();
      next = n;
    }
  };
  std::vector<std::thread> pool;
  const unsigned extra = static_cast<unsigned>(std::min<std::size_t>(threads, std::max<std::size_t>(n, 1))) - 1;
  pool.reserve(extra);
  for (unsigned w = 1; w <= extra; ++w) pool.emplace_back(worker, w);
  worker(0);
  for (auto& t : pool) t.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace

CsvColumnFile::CsvColumnFile(std::string path) : path_(std::move(path)) {
  const int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw CsvColumnError("cannot read " + path_ + ": " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    void* m = ::mmap(nullptr, static_cast<std::size_t>(st.st_size), PROT_READ, MAP_PRIVATE, fd, 0);
    if (m != MAP_FAILED) {
      data_ = static_cast<const char*>(m);
      size_ = static_cast<std::size_t>(st.st_size);
      mapped_ = true;
      ::madvise(m, size_, MADV_WILLNEED);
    }
  }
  if (!mapped_) {
    // A pipe or another file that cannot be mapped: read it whole.
    char buf[1 << 16];
    for (;;) {
      const ssize_t n = ::read(fd, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        ::close(fd);
        throw CsvColumnError("error while reading " + path_ + ": " + std::strerror(errno));
      }
      if (n == 0) break;
      owned_.append(buf, static_cast<std::size_t>(n));
    }
    data_ = owned_.data();
    size_ = owned_.size();
  }
  ::close(fd);
  // The header: the first line neither blank nor a comment.
  std::size_t pos = 0;
  if (size_ >= 3 && std::memcmp(data_, "\xEF\xBB\xBF", 3) == 0) pos = 3;
  std::uint64_t line = 0;
  while (pos < size_) {
    const char* le = line_end(data_ + pos, data_ + size_);
    ++line;
    const std::size_t next = static_cast<std::size_t>(le - data_) + 1;
    if (!skipped_line(data_ + pos, le)) {
      std::string_view h(data_ + pos, static_cast<std::size_t>(le - (data_ + pos)));
      for (std::size_t b = 0;;) {
        const std::size_t c = h.find(',', b);
        header_.emplace_back(trim(h.substr(b, c == std::string_view::npos ? std::string_view::npos : c - b)));
        if (c == std::string_view::npos) break;
        b = c + 1;
      }
      header_line_ = line;
      body_ = std::min(next, size_);
      return;
    }
    pos = next;
  }
  throw CsvColumnError(path_ + ": no header line (an empty file?)");
}

CsvColumnFile::~CsvColumnFile() {
  if (mapped_) ::munmap(const_cast<char*>(data_), size_);
}

void CsvColumnFile::release_pages() const {
  if (mapped_) ::madvise(const_cast<char*>(data_), size_, MADV_DONTNEED);
}

std::optional<std::size_t> CsvColumnFile::column(std::string_view name) const {
  for (std::size_t i = 0; i < header_.size(); ++i)
    if (header_[i] == name) return i;
  return std::nullopt;
}

CsvColumnFile::Result CsvColumnFile::read(const Request& q) const {
  const std::size_t ncells = header_.size();
  for (std::size_t c : q.numeric)
    if (c >= ncells) throw std::invalid_argument("CsvColumnFile::read: column index beyond the header");
  if (q.text && *q.text >= ncells) throw std::invalid_argument("CsvColumnFile::read: text column beyond the header");
  const unsigned threads = std::max(1u, q.threads);
  const auto pieces = cut_pieces(data_, body_, size_);
  const bool filter = q.text && q.text_value;
  auto kept = [&](const char* p, const char* le) {
    if (skipped_line(p, le)) return false;
    return !filter || trim(cell_at(p, le, *q.text)) == *q.text_value;
  };

  // Pass 1: the kept rows of each piece, so that pass 2 writes every value in place.
  std::vector<std::size_t> first_row(pieces.size() + 1, 0);
  run_pieces(
      pieces.size(), threads,
      [&](std::size_t k) {
        std::size_t n = 0;
        const char* e = data_ + pieces[k].second;
        for (const char* p = data_ + pieces[k].first; p < e;) {
          const char* le = line_end(p, e);
          n += kept(p, le) ? 1 : 0;
          p = le + 1;
        }
        first_row[k + 1] = n;
      },
      [](std::size_t) {});
  for (std::size_t k = 0; k < pieces.size(); ++k) first_row[k + 1] += first_row[k];
  const std::size_t rows = first_row.back();

  Result r;
  r.numeric.resize(q.numeric.size());
  for (auto& v : r.numeric) v.resize(rows);
  r.rows_without_numbers = q.numeric.empty() ? rows : 0;

  // Pass 2: the values. Each cell index maps to its output slot (or none).
  std::vector<int> slot(ncells, -1);
  for (std::size_t s = 0; s < q.numeric.size(); ++s)
    if (slot[q.numeric[s]] < 0) slot[q.numeric[s]] = static_cast<int>(s);
  // A column asked for twice is parsed once and copied.
  std::vector<std::pair<std::size_t, std::size_t>> copies;
  for (std::size_t s = 0; s < q.numeric.size(); ++s)
    if (static_cast<std::size_t>(slot[q.numeric[s]]) != s) copies.emplace_back(static_cast<std::size_t>(slot[q.numeric[s]]), s);
  struct Fault {
    std::size_t offset = 0;  ///< of the line
    std::string what;        ///< after "line N"
  };
  std::vector<std::optional<Fault>> faults(pieces.size());
  std::vector<std::vector<std::string>> texts(pieces.size());
  std::atomic<std::size_t> done_bytes{0};
  std::vector<double*> outs(q.numeric.size());
  for (std::size_t s = 0; s < q.numeric.size(); ++s) outs[s] = r.numeric[s].data();

  run_pieces(
      pieces.size(), threads,
      [&](std::size_t k) {
        std::size_t row = first_row[k];
        const char* e = data_ + pieces[k].second;
        auto& tv = texts[k];
        std::vector<double> value(q.numeric.size());  // this line's, stored once it is kept
        // Everything the line loop reads, in locals (see digit_run).
        const int* const slots = slot.data();
        double* const* const out_ptr = outs.data();
        const std::size_t nvalues = value.size();
        double* const values = value.data();
        const bool has_text = q.text.has_value();
        const std::size_t text_cell = has_text ? *q.text : ncells;
        for (const char* p = data_ + pieces[k].first; p < e;) {
          // The common line, in one pass: numbers read where they stand, the
          // other cells stepped over; anything unusual takes the general path.
          if (*p != '#' && !blank_char(*p) && *p != '\n') {
            std::string_view text;
            std::size_t cell = 0;
            const char* b = p;
            const char* c = nullptr;
            for (;;) {
              const int s = cell < ncells ? slots[cell] : -1;
              if (s >= 0) {
                c = scan_number(b, e, values[s]);
                if (!c || (c < e && *c != ',' && *c != '\n')) {
                  c = nullptr;
                  break;
                }
              } else {
                c = b;
                while (c < e && *c != ',' && *c != '\n') ++c;
                if (has_text && cell == text_cell) text = trim(std::string_view(b, static_cast<std::size_t>(c - b)));
              }
              ++cell;
              if (c == e || *c == '\n') break;
              b = c + 1;
            }
            if (c && cell == ncells) {
              if (!filter || text == *q.text_value) {
                if (has_text && tv.size() < 64 && std::find(tv.begin(), tv.end(), text) == tv.end()) tv.emplace_back(text);
                for (const auto& [from, to] : copies) values[to] = values[from];
                for (std::size_t sl = 0; sl < nvalues; ++sl) out_ptr[sl][row] = values[sl];
                ++row;
              }
              p = c + 1;
              continue;
            }
          }
          const char* le = line_end(p, e);
          const char* next = le + 1;
          if (skipped_line(p, le)) {
            p = next;
            continue;
          }
          std::string_view text;
          std::size_t cell = 0;
          const char* b = p;
          bool bad = false;
          for (;;) {
            const char* c = b;
            while (c < le && *c != ',') ++c;
            if (cell < ncells) {
              if (q.text && cell == *q.text) text = trim(std::string_view(b, static_cast<std::size_t>(c - b)));
              const int s = slot[cell];
              if (s >= 0 && !parse_number(b, c, value[static_cast<std::size_t>(s)])) {
                // Remember the fault; a filtered-out row is no fault (checked below).
                if (!bad) {
                  bad = true;
                  faults[k] = Fault{static_cast<std::size_t>(p - data_),
                                    "column " + header_[cell] + ": '" + std::string(trim(std::string_view(b, static_cast<std::size_t>(c - b)))) +
                                        "' is not a finite number"};
                }
              }
            }
            ++cell;
            if (c >= le) break;
            b = c + 1;
          }
          if (filter && text != *q.text_value) {
            if (bad) faults[k].reset();
            p = next;
            continue;
          }
          if (cell != ncells) {
            faults[k] = Fault{static_cast<std::size_t>(p - data_),
                              std::to_string(cell) + " cells, the header has " + std::to_string(ncells)};
            return;
          }
          if (bad) return;
          if (q.text && tv.size() < 64 && std::find(tv.begin(), tv.end(), text) == tv.end()) tv.emplace_back(text);
          for (const auto& [from, to] : copies) value[to] = value[from];
          for (std::size_t s = 0; s < value.size(); ++s) outs[s][row] = value[s];
          ++row;
          p = next;
        }
        done_bytes += pieces[k].second - pieces[k].first;
      },
      [&](std::size_t) {
        if (q.progress) q.progress(done_bytes.load(), size_);
      });
  for (std::size_t k = 0; k < pieces.size(); ++k) {
    if (!faults[k]) continue;
    const std::uint64_t line = 1 + static_cast<std::uint64_t>(std::count(data_, data_ + faults[k]->offset, '\n'));
    throw CsvColumnError(path_ + ": line " + std::to_string(line) + ", " + faults[k]->what);
  }
  for (const auto& tv : texts)
    for (const auto& t : tv)
      if (r.text_values.size() < 64 && std::find(r.text_values.begin(), r.text_values.end(), t) == r.text_values.end())
        r.text_values.push_back(t);
  if (q.progress) q.progress(size_, size_);
  return r;
}

std::uint64_t CsvColumnFile::line_of_row(const Request& q, std::size_t row) const {
  std::uint64_t line = header_line_;
  std::size_t n = 0;
  const char* e = data_ + size_;
  for (const char* p = data_ + body_; p < e;) {
    const char* le = line_end(p, e);
    ++line;
    if (!skipped_line(p, le) && (!(q.text && q.text_value) || trim(cell_at(p, le, *q.text)) == *q.text_value)) {
      if (n == row) return line;
      ++n;
    }
    p = le + 1;
  }
  return 0;
}

}  // namespace navcal::drivers::formats
