#pragma once
// SQLite connection, statements and migrations. WAL mode, synchronous=FULL,
// foreign keys on, busy timeout 5 s.
//
// Threads: one Database (one SQLite connection) may be shared by threads. It
// guards the connection with an internal recursive mutex:
//   * every Statement from Database::prepare holds that lock from preparation
//     until it is destroyed, so its bind/step/column calls, the connection's
//     error message and last_insert_id() all belong to one thread at a time;
//   * a Transaction holds the lock from BEGIN to COMMIT/ROLLBACK, so another
//     thread's statements can never slip into it;
//   * the mutex is recursive, so one thread may hold several Statements and a
//     Transaction at once (a repository method preparing two statements in a
//     row, or inside a transaction, cannot deadlock itself).
// Consequences for callers: keep Statements and Transactions short-lived and
// local; never keep one alive while waiting for another thread (a future, a
// condition variable, a join) that may itself use the same Database — that is
// the one way to deadlock. Statements and Transactions must not outlive their
// Database. Several Database objects on one file (other threads or processes)
// are also fine: SQLite serialises their writers and busy_timeout waits.
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;

namespace navcal::db {

class DbError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  /// `sqlite_code` is SQLite's extended result code (e.g. 2067 for a UNIQUE
  /// constraint), so a caller can tell "busy" from "constraint" without parsing text.
  DbError(const std::string& what, int sqlite_code) : std::runtime_error(what), code_(sqlite_code) {}
  /// SQLite's extended result code; 0 when the error did not come from SQLite.
  int code() const noexcept { return code_; }

 private:
  int code_ = 0;
};

class Statement {
 public:
  /// A statement on a connection the caller guards itself (no lock is taken).
  /// Prefer Database::prepare, which also locks the Database for the
  /// Statement's lifetime.
  Statement(sqlite3* db, std::string_view sql);
  ~Statement();
  Statement(Statement&&) noexcept;
  Statement& operator=(Statement&&) = delete;
  Statement(const Statement&) = delete;

  // Parameter indices are 1-based, as in SQLite. Binding a NaN double binds NULL
  // (SQLite has no NaN); repositories map NULL back to NaN where that is meant.
  Statement& bind(int i, std::int64_t v);
  Statement& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Statement& bind(int i, double v);
  Statement& bind(int i, std::string_view text);
  Statement& bind(int i, const char* text) { return bind(i, std::string_view(text)); }
  Statement& bind_blob(int i, const void* data, std::size_t n);
  Statement& bind_null(int i);
  /// Steps once; true while a row is available.
  bool step();
  /// Runs to completion (for statements without rows; rows are skipped), then
  /// resets, so it can be bound and run again. Bindings are kept.
  void run();
  /// Rewinds for another execution; bindings are kept.
  void reset();

  // Column indices are 0-based, as in SQLite.
  std::int64_t col_int(int i) const;
  double col_double(int i) const;
  std::string col_text(int i) const;
  std::vector<std::uint8_t> col_blob(int i) const;
  /// The current row's blob without a copy; valid until the next step/reset.
  std::span<const std::uint8_t> col_blob_view(int i) const;
  bool col_is_null(int i) const;

 private:
  friend class Database;
  Statement(std::unique_lock<std::recursive_mutex> lock, sqlite3* db, std::string_view sql);
  void check_column(int i) const;
  [[noreturn]] void fail(const char* what, int rc) const;

  std::unique_lock<std::recursive_mutex> lock_;  ///< empty for the unguarded constructor
  sqlite3* db_;
  sqlite3_stmt* stmt_;
  std::string sql_;      ///< for error messages
  bool has_row_ = false; ///< the last step() produced a row (columns are readable)
};

class Database {
 public:
  /// Opens (creating) the file and applies every pending migration.
  /// ":memory:" is allowed for tests. Throws DbError naming the path when the
  /// file cannot be opened, and when it was written by a newer schema version.
  static std::shared_ptr<Database> open(const std::string& path);
  /// A second connection to `db`'s file, for a long read beside the work of
  /// `db`'s own (a Statement holds its connection for its lifetime; in WAL mode
  /// a reader on another connection neither waits for nor blocks the writer).
  /// `db` itself for an in-memory database, which no other connection sees.
  static std::shared_ptr<Database> reader_beside(const std::shared_ptr<Database>& db);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  /// The Statement holds this Database's lock until it is destroyed.
  Statement prepare(std::string_view sql);
  void exec(std::string_view sql);
  /// Meaningful only while the inserting Statement is still alive (or under lock()).
  std::int64_t last_insert_id() const;
  int schema_version() const;
  /// The newest schema version this build knows (and creates).
  static int latest_schema_version();
  const std::string& path() const { return path_; }
  /// Holds the connection for a sequence of calls that must not interleave with
  /// other threads (e.g. exec(...) followed by last_insert_id()).
  [[nodiscard]] std::unique_lock<std::recursive_mutex> lock() const;

  /// RAII transaction: BEGIN IMMEDIATE … COMMIT, ROLLBACK when not committed.
  /// Holds the Database's lock for its lifetime. Nested Transactions on the
  /// same thread become SAVEPOINTs inside the outer one.
  class Transaction {
   public:
    explicit Transaction(Database& db);
    ~Transaction();
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;
    void commit();

   private:
    std::unique_lock<std::recursive_mutex> lock_;
    Database& db_;
    int depth_ = 0;  ///< 0: the outer transaction; n > 0: savepoint n
    bool done_ = false;
  };

 private:
  Database(sqlite3* h, std::string path);
  void configure();
  void migrate();
  sqlite3* h_;
  std::string path_;
  mutable std::recursive_mutex mu_;
  int tx_depth_ = 0;  ///< open Transactions on this connection (guarded by mu_)
};

}  // namespace navcal::db
