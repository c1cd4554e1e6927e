#pragma once
// SQLite connection, statements and migrations. WAL mode, synchronous=FULL,
// foreign keys on, busy timeout. One Database per thread that writes; SQLite
// itself serialises writers across connections.
#include <cstdint>
#include <memory>
#include <optional>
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
};

class Statement {
 public:
  Statement(sqlite3* db, std::string_view sql);
  ~Statement();
  Statement(Statement&&) noexcept;
  Statement& operator=(Statement&&) = delete;
  Statement(const Statement&) = delete;

  Statement& bind(int i, std::int64_t v);
  Statement& bind(int i, double v);
  Statement& bind(int i, std::string_view text);
  Statement& bind_blob(int i, const void* data, std::size_t n);
  Statement& bind_null(int i);
  /// Steps once; true while a row is available.
  bool step();
  /// Runs to completion (for statements without rows).
  void run();
  void reset();

  std::int64_t col_int(int i) const;
  double col_double(int i) const;
  std::string col_text(int i) const;
  std::vector<std::uint8_t> col_blob(int i) const;
  bool col_is_null(int i) const;

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_;
};

class Database {
 public:
  /// Opens (creating) the file and applies every pending migration.
  /// ":memory:" is allowed for tests.
  static std::shared_ptr<Database> open(const std::string& path);
  ~Database();

  Statement prepare(std::string_view sql);
  void exec(std::string_view sql);
  std::int64_t last_insert_id() const;
  int schema_version() const;
  const std::string& path() const { return path_; }

  /// RAII transaction: BEGIN IMMEDIATE … COMMIT, ROLLBACK when not committed.
  class Transaction {
   public:
    explicit Transaction(Database& db);
    ~Transaction();
    void commit();

   private:
    Database& db_;
    bool done_ = false;
  };

 private:
  Database(sqlite3* h, std::string path);
  void migrate();
  sqlite3* h_;
  std::string path_;
};

}  // namespace navcal::db
