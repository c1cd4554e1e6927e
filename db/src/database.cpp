#include "navcal/db/database.hpp"

#include <sodium.h>
#include <sqlite3.h>

#include <cctype>
#include <climits>
#include <utility>

#include "detail.hpp"
#include "schema.hpp"

namespace navcal::db {
namespace {

constexpr int kBusyTimeoutMs = 5000;

/// The SQL for an error message: whitespace collapsed, long statements cut.
std::string sql_snippet(std::string_view sql) {
  constexpr std::size_t kMax = 160;
  std::string out;
  bool space = false;
  for (char c : sql) {
    if (std::isspace(static_cast<unsigned char>(c))) {
      space = !out.empty();
      continue;
    }
    if (space) out.push_back(' ');
    space = false;
    out.push_back(c);
    if (out.size() >= kMax) {
      out += "…";
      break;
    }
  }
  return out;
}

bool is_memory_path(const std::string& path) { return path.empty() || path == ":memory:"; }

}  // namespace

// ---- Statement --------------------------------------------------------------

Statement::Statement(sqlite3* db, std::string_view sql) : db_(db), stmt_(nullptr), sql_(sql) {
  if (db_ == nullptr) throw DbError("cannot prepare [SQL: " + sql_snippet(sql) + "]: no database connection");
  if (sql.size() > static_cast<std::size_t>(INT_MAX)) throw DbError("cannot prepare a statement of " + std::to_string(sql.size()) + " bytes");
  const char* tail = nullptr;
  int rc = sqlite3_prepare_v2(db_, sql.data(), static_cast<int>(sql.size()), &stmt_, &tail);
  if (rc != SQLITE_OK) {
    std::string msg = sqlite3_errmsg(db_);
    sqlite3_finalize(stmt_);
    stmt_ = nullptr;
    throw DbError("prepare failed: " + msg + " [SQL: " + sql_snippet(sql) + "]", rc);
  }
  if (stmt_ == nullptr) throw DbError("prepare failed: the SQL holds no statement [SQL: " + sql_snippet(sql) + "]");
  // A second statement in the text would silently be ignored by SQLite; refuse it.
  const char* end = sql.data() + sql.size();
  if (tail != nullptr && tail < end) {
    sqlite3_stmt* extra = nullptr;
    rc = sqlite3_prepare_v2(db_, tail, static_cast<int>(end - tail), &extra, nullptr);
    const bool more = rc != SQLITE_OK || extra != nullptr;
    sqlite3_finalize(extra);
    if (more) {
      sqlite3_finalize(stmt_);
      stmt_ = nullptr;
      throw DbError("prepare failed: more than one SQL statement (use Database::exec for scripts) [SQL: " +
                    sql_snippet(sql) + "]");
    }
  }
}

Statement::Statement(std::unique_lock<std::recursive_mutex> lock, sqlite3* db, std::string_view sql)
    : Statement(db, sql) {
  lock_ = std::move(lock);
}

Statement::~Statement() {
  if (stmt_ != nullptr) sqlite3_finalize(stmt_);
}

Statement::Statement(Statement&& o) noexcept
    : lock_(std::move(o.lock_)),
      db_(std::exchange(o.db_, nullptr)),
      stmt_(std::exchange(o.stmt_, nullptr)),
      sql_(std::move(o.sql_)),
      has_row_(std::exchange(o.has_row_, false)) {}

void Statement::fail(const char* what, int rc) const {
  std::string msg = db_ != nullptr ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
  throw DbError(std::string(what) + " failed: " + msg + " [SQL: " + sql_snippet(sql_) + "]", rc);
}

Statement& Statement::bind(int i, std::int64_t v) {
  if (int rc = sqlite3_bind_int64(stmt_, i, v); rc != SQLITE_OK) fail(("bind #" + std::to_string(i)).c_str(), rc);
  return *this;
}

Statement& Statement::bind(int i, double v) {
  if (int rc = sqlite3_bind_double(stmt_, i, v); rc != SQLITE_OK) fail(("bind #" + std::to_string(i)).c_str(), rc);
  return *this;
}

Statement& Statement::bind(int i, std::string_view text) {
  // A null pointer would bind NULL; an empty string must stay an empty string.
  const char* p = text.data() != nullptr ? text.data() : "";
  int rc = sqlite3_bind_text64(stmt_, i, p, text.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  if (rc != SQLITE_OK) fail(("bind #" + std::to_string(i)).c_str(), rc);
  return *this;
}

Statement& Statement::bind_blob(int i, const void* data, std::size_t n) {
  static const std::uint8_t kEmpty = 0;
  const void* p = data != nullptr ? data : &kEmpty;
  int rc = sqlite3_bind_blob64(stmt_, i, p, n, SQLITE_TRANSIENT);
  if (rc != SQLITE_OK) fail(("bind #" + std::to_string(i)).c_str(), rc);
  return *this;
}

Statement& Statement::bind_null(int i) {
  if (int rc = sqlite3_bind_null(stmt_, i); rc != SQLITE_OK) fail(("bind #" + std::to_string(i)).c_str(), rc);
  return *this;
}

bool Statement::step() {
  if (stmt_ == nullptr) throw DbError("step on a moved-from statement");
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return has_row_ = true;
  has_row_ = false;
  if (rc == SQLITE_DONE) return false;
  std::string msg = sqlite3_errmsg(db_);
  sqlite3_reset(stmt_);  // leave it reusable; the error is reported here
  throw DbError("step failed: " + msg + " [SQL: " + sql_snippet(sql_) + "]", rc);
}

void Statement::run() {
  while (step()) {
  }
  reset();
}

void Statement::reset() {
  if (stmt_ == nullptr) throw DbError("reset on a moved-from statement");
  sqlite3_reset(stmt_);  // its return repeats the last step's error, already reported
  has_row_ = false;
}

void Statement::check_column(int i) const {
  if (stmt_ == nullptr) throw DbError("column read on a moved-from statement");
  if (!has_row_) throw DbError("column " + std::to_string(i) + " read without a current row [SQL: " + sql_snippet(sql_) + "]");
  const int n = sqlite3_column_count(stmt_);
  if (i < 0 || i >= n) {
    throw DbError("column " + std::to_string(i) + " out of range (the statement has " + std::to_string(n) +
                  ") [SQL: " + sql_snippet(sql_) + "]");
  }
}

std::int64_t Statement::col_int(int i) const {
  check_column(i);
  return sqlite3_column_int64(stmt_, i);
}

double Statement::col_double(int i) const {
  check_column(i);
  return sqlite3_column_double(stmt_, i);
}

std::string Statement::col_text(int i) const {
  check_column(i);
  const auto* p = sqlite3_column_text(stmt_, i);
  const int n = sqlite3_column_bytes(stmt_, i);
  return p != nullptr ? std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(n)) : std::string();
}

std::span<const std::uint8_t> Statement::col_blob_view(int i) const {
  check_column(i);
  const auto* p = static_cast<const std::uint8_t*>(sqlite3_column_blob(stmt_, i));  // before _bytes, as SQLite asks
  const int n = sqlite3_column_bytes(stmt_, i);
  if (p == nullptr || n <= 0) return {};
  return {p, static_cast<std::size_t>(n)};
}

std::vector<std::uint8_t> Statement::col_blob(int i) const {
  auto v = col_blob_view(i);
  return {v.begin(), v.end()};
}

bool Statement::col_is_null(int i) const {
  check_column(i);
  return sqlite3_column_type(stmt_, i) == SQLITE_NULL;
}

// ---- Database ----------------------------------------------------------------

Database::Database(sqlite3* h, std::string path) : h_(h), path_(std::move(path)) {}

Database::~Database() { sqlite3_close_v2(h_); }

std::shared_ptr<Database> Database::open(const std::string& path) {
  if (sodium_init() < 0) throw DbError("libsodium could not be initialised (needed for hashes and secrets)");
  sqlite3* h = nullptr;
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX;
  const int rc = sqlite3_open_v2(path.c_str(), &h, flags, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = h != nullptr ? sqlite3_errmsg(h) : sqlite3_errstr(rc);
    sqlite3_close_v2(h);
    std::string hint = (rc & 0xFF) == SQLITE_CANTOPEN ? " (check that the directory exists and is writable)" : "";
    throw DbError("cannot open database '" + path + "': " + msg + hint, rc);
  }
  std::shared_ptr<Database> db(new Database(h, path));
  try {
    db->configure();
    db->migrate();
  } catch (const DbError& e) {
    throw DbError("database '" + path + "': " + e.what(), e.code());
  }
  return db;
}

std::shared_ptr<Database> Database::reader_beside(const std::shared_ptr<Database>& db) {
  if (!db) throw DbError("reader_beside: no database");
  return is_memory_path(db->path()) ? db : open(db->path());
}

void Database::configure() {
  sqlite3_extended_result_codes(h_, 1);
  sqlite3_busy_timeout(h_, kBusyTimeoutMs);
  {
    auto st = prepare("PRAGMA journal_mode=WAL");
    const std::string mode = st.step() ? st.col_text(0) : std::string();
    if (!is_memory_path(path_) && mode != "wal") {
      throw DbError("could not switch to WAL journal mode (SQLite kept '" + mode +
                    "'); keep the database on a local file system");
    }
  }
  exec("PRAGMA synchronous=FULL");
  exec("PRAGMA foreign_keys=ON");
  auto st = prepare("PRAGMA foreign_keys");
  if (!st.step() || st.col_int(0) != 1) throw DbError("this SQLite build cannot enforce foreign keys");
}

int Database::latest_schema_version() { return detail::migrations().back().version; }

int Database::schema_version() const {
  auto lk = lock();
  Statement has(h_, "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'schema_migrations'");
  if (!has.step()) return 0;
  Statement v(h_, "SELECT COALESCE(MAX(version), 0) FROM schema_migrations");
  v.step();
  return static_cast<int>(v.col_int(0));
}

void Database::migrate() {
  const int latest = latest_schema_version();
  auto refuse_newer = [&](int found) {
    throw DbError("schema version " + std::to_string(found) + " is newer than this navcal supports (" +
                  std::to_string(latest) + "); run the navcal release that wrote it, or a newer one");
  };
  int current = schema_version();
  if (current > latest) refuse_newer(current);
  if (current == latest) return;

  Transaction tx(*this);
  current = schema_version();  // again under the write lock: another process may have migrated
  if (current > latest) refuse_newer(current);
  exec(
      "CREATE TABLE IF NOT EXISTS schema_migrations ("
      " version INTEGER PRIMARY KEY, description TEXT NOT NULL, applied_at_ms INTEGER NOT NULL)");
  for (const auto& m : detail::migrations()) {
    if (m.version <= current) continue;
    try {
      exec(m.sql);
      auto st = prepare(
          "INSERT INTO schema_migrations (version, description, applied_at_ms)"
          " VALUES (?, ?, ?)");
      st.bind(1, m.version).bind(2, m.description).bind(3, detail::now_ms()).run();
    } catch (const DbError& e) {
      throw DbError("applying schema migration v" + std::to_string(m.version) + " (" + std::string(m.description) +
                        "): " + e.what(),
                    e.code());
    }
  }
  tx.commit();
}

Statement Database::prepare(std::string_view sql) { return Statement(std::unique_lock(mu_), h_, sql); }

void Database::exec(std::string_view sql) {
  auto lk = lock();
  const std::string text(sql);  // sqlite3_exec wants a terminated string
  char* err = nullptr;
  const int rc = sqlite3_exec(h_, text.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = err != nullptr ? err : sqlite3_errmsg(h_);
    sqlite3_free(err);
    throw DbError("exec failed: " + msg + " [SQL: " + sql_snippet(sql) + "]", rc);
  }
}

std::int64_t Database::last_insert_id() const {
  auto lk = lock();
  return sqlite3_last_insert_rowid(h_);
}

std::unique_lock<std::recursive_mutex> Database::lock() const { return std::unique_lock(mu_); }

// ---- Transaction ---------------------------------------------------------------

Database::Transaction::Transaction(Database& db) : lock_(db.mu_), db_(db), depth_(db.tx_depth_) {
  if (depth_ == 0) {
    db_.exec("BEGIN IMMEDIATE");
  } else {
    db_.exec("SAVEPOINT navcal_tx_" + std::to_string(depth_));
  }
  ++db_.tx_depth_;
}

void Database::Transaction::commit() {
  if (done_) throw DbError("transaction committed twice or after it was rolled back");
  if (db_.tx_depth_ != depth_ + 1) throw DbError("an outer transaction committed while an inner one is still open");
  if (depth_ == 0) {
    db_.exec("COMMIT");
  } else {
    db_.exec("RELEASE navcal_tx_" + std::to_string(depth_));
  }
  done_ = true;
  --db_.tx_depth_;
}

Database::Transaction::~Transaction() {
  if (done_) return;
  // Errors are ignored here: SQLite may already have rolled back (e.g. after
  // SQLITE_FULL), and a destructor cannot report anything useful.
  if (depth_ == 0) {
    if (sqlite3_get_autocommit(db_.h_) == 0) sqlite3_exec(db_.h_, "ROLLBACK", nullptr, nullptr, nullptr);
  } else {
    const std::string sp = "navcal_tx_" + std::to_string(depth_);
    sqlite3_exec(db_.h_, ("ROLLBACK TO " + sp).c_str(), nullptr, nullptr, nullptr);
    sqlite3_exec(db_.h_, ("RELEASE " + sp).c_str(), nullptr, nullptr, nullptr);
  }
  --db_.tx_depth_;
}

}  // namespace navcal::db
