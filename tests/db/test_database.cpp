// Connection settings, migrations, statements and transactions.
#include "test_support.hpp"

namespace navcal::db::test {
namespace {

class DatabaseTest : public DbTest {
 protected:
  /// Takes a file of this build back to v4 as the release before v5 wrote it:
  /// no user revocation, no webhooks, no stored Idempotency-Keys.
  void take_back_to_v4() {
    db->exec("DROP TABLE idempotency_keys");
    db->exec("DROP TABLE webhook_attempts");  // its triggers and index go with it
    db->exec("DROP TABLE webhook_deliveries");
    db->exec("DROP TABLE webhooks");
    db->exec("ALTER TABLE users DROP COLUMN revoked");
    db->exec("ALTER TABLE users DROP COLUMN revoked_at_ms");
    db->exec("ALTER TABLE tokens DROP COLUMN revoked_at_ms");
    db->exec("DELETE FROM schema_migrations WHERE version = 5");
  }
  /// Takes the file back to schema v2 as that release wrote it.
  void take_back_to_v2() {
    take_back_to_v4();
    db->exec("DROP TABLE standards");
    db->exec("DROP TABLE terminals");
    db->exec("DROP TABLE customers");
    db->exec("DROP TABLE prompts");
    db->exec("ALTER TABLE results DROP COLUMN run");
    db->exec("ALTER TABLE results DROP COLUMN after_s");
    db->exec("DELETE FROM schema_migrations WHERE version >= 3");
  }
};

TEST_F(DatabaseTest, FileDatabaseRunsInWalModeWithSynchronousFull) {
  // Guards the durability settings the technical record relies on (DESIGN "Data").
  auto mode = db->prepare("PRAGMA journal_mode");
  ASSERT_TRUE(mode.step());
  EXPECT_EQ(mode.col_text(0), "wal");
  EXPECT_EQ(scalar(*db, "PRAGMA synchronous"), 2) << "2 is FULL";
  EXPECT_EQ(scalar(*db, "PRAGMA foreign_keys"), 1);
  EXPECT_EQ(scalar(*db, "PRAGMA busy_timeout"), 5000);
}

TEST_F(DatabaseTest, NewFileIsAtTheLatestSchemaVersion) {
  EXPECT_EQ(db->schema_version(), Database::latest_schema_version());
  EXPECT_EQ(db->schema_version(), 5);
  for (const char* table : {"jobs", "job_steps", "imu_blocks", "results", "users", "tokens", "sessions", "settings",
                            "audit_log", "schema_migrations", "prompts", "customers", "terminals", "standards",
                            "webhooks", "webhook_deliveries", "webhook_attempts", "idempotency_keys"}) {
    auto st = db->prepare("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = ?");
    st.bind(1, table);
    ASSERT_TRUE(st.step());
    EXPECT_EQ(st.col_int(0), 1) << table;
  }
}

TEST_F(DatabaseTest, ReopeningAnExistingFileAppliesNothing) {
  const auto applied_at = scalar(*db, "SELECT applied_at_ms FROM schema_migrations WHERE version = 1");
  const auto id = JobRepository(db).create("st1", "{}", "alice");
  reopen();
  const int latest = Database::latest_schema_version();
  EXPECT_EQ(db->schema_version(), latest);
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM schema_migrations"), latest);
  EXPECT_EQ(scalar(*db, "SELECT applied_at_ms FROM schema_migrations WHERE version = 1"), applied_at);
  ASSERT_TRUE(JobRepository(db).get(id).has_value()) << "data survives reopen";
  reopen();
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM schema_migrations"), latest);
}

// A database of the previous version (v1: jobs without a priority) opened by this
// one: v2 is applied once, every job is kept, and it runs at priority 0.
TEST_F(DatabaseTest, VersionOneFileIsMigratedKeepingItsJobs) {
  JobRepository jobs(db);
  const auto a = jobs.create("st1", R"({"items":["scale_factor"]})", "alice");
  jobs.set_state(a, "done", "14 results");
  const auto b = jobs.create("st1", "{}", "bob");
  // Take the file back to v1 as that release wrote it.
  take_back_to_v2();
  db->exec("DROP INDEX jobs_queue");
  db->exec("ALTER TABLE jobs DROP COLUMN priority");
  db->exec("ALTER TABLE jobs DROP COLUMN revision");
  db->exec("DELETE FROM schema_migrations WHERE version = 2");
  reopen();
  EXPECT_EQ(db->schema_version(), Database::latest_schema_version());
  JobRepository after(db);
  ASSERT_TRUE(after.get(a).has_value());
  EXPECT_EQ(after.get(a)->state, "done");
  EXPECT_EQ(after.get(a)->message, "14 results");
  EXPECT_EQ(after.get(a)->priority, 0);
  EXPECT_EQ(after.next_queued("st1")->id, b);
  const auto c = after.create("st1", "{}", "carol", 5);
  EXPECT_EQ(after.next_queued("st1")->id, c) << "the migrated queue orders by priority";
}

// A v2 database (results without run or hold time, no prompts) opened by this
// one: v3 is applied once and every result is kept, as not per run.
TEST_F(DatabaseTest, VersionTwoFileIsMigratedKeepingItsResults) {
  const auto job = JobRepository(db).create("st1", "{}", "alice");
  ResultRow r;
  r.job_id = job;
  r.item = "bias";
  r.axis = "x";
  r.quantity = "bias_dph";
  r.value = 0.25;
  r.U = 0.01;
  ResultRepository(db).add({r});
  take_back_to_v2();
  reopen();
  EXPECT_EQ(db->schema_version(), Database::latest_schema_version());
  const auto rows = ResultRepository(db).for_job(job);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].value, 0.25);
  EXPECT_EQ(rows[0].run, 0);
  EXPECT_TRUE(std::isnan(rows[0].after_s));
  PromptRepository prompts(db);
  prompts.ask(prompt_row(job, "appearance.case", "Case intact?"));
  EXPECT_TRUE(prompts.answer(job, "appearance.case", "pass", "", "alice"));
}

// A database of v4 (users that cannot be revoked, no webhooks) opened by this
// one: v5 is applied once; every user, token, session and job is kept, nobody
// is revoked by it, and the new tables work.
TEST_F(DatabaseTest, VersionFourFileIsMigratedKeepingItsUsersAndTokens) {
  AuthRepository auth(db);
  const auto alice = auth.add_user("alice", "hash-a", "admin");
  const auto live_token = auth.add_token("lims", "operator", "hash-live");
  const auto old_token = auth.add_token("old", "reviewer", "hash-old");
  auth.revoke_token(old_token);
  auth.add_session({"sess", alice, "csrf", std::numeric_limits<std::int64_t>::max()});
  const auto job = JobRepository(db).create("st1", "{}", "alice", 3);
  take_back_to_v4();
  // The v4 release goes on writing rows without the new columns.
  db->exec("INSERT INTO users (username, password_hash, role, created_at_ms) VALUES ('bob', 'hash-b', 'operator', 7)");
  ASSERT_EQ(db->schema_version(), 4);

  reopen();
  EXPECT_EQ(db->schema_version(), 5);
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM schema_migrations WHERE version = 5"), 1);
  AuthRepository after(db);
  const auto a = after.user_by_id(alice);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->password_hash, "hash-a");
  EXPECT_FALSE(a->revoked);
  EXPECT_EQ(a->revoked_at_ms, 0);
  const auto b = after.user_by_name("bob");
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->created_at_ms, 7);
  EXPECT_FALSE(b->revoked);
  EXPECT_FALSE(after.token_by_hash("hash-live")->revoked);
  EXPECT_EQ(after.token_by_id(live_token)->name, "lims");
  EXPECT_TRUE(after.token_by_hash("hash-old")->revoked) << "a revocation made before v5 stands";
  EXPECT_EQ(after.token_by_hash("hash-old")->revoked_at_ms, 0) << "its time was not kept then";
  EXPECT_TRUE(after.session("sess", 0).has_value());
  EXPECT_EQ(JobRepository(db).get(job)->priority, 3);
  // The new parts work on the migrated file.
  EXPECT_EQ(after.revoke_user(b->id), AuthRepository::UserRevocation::revoked);
  EXPECT_EQ(after.revoke_user(alice), AuthRepository::UserRevocation::last_admin);
  for (const char* table : {"webhooks", "webhook_deliveries", "webhook_attempts", "idempotency_keys"})
    EXPECT_EQ(scalar(*db, std::string("SELECT COUNT(*) FROM ") + table), 0) << table;
  reopen();
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM schema_migrations"), 5) << "applied once";
}

TEST_F(DatabaseTest, FileFromANewerSchemaIsRefused) {
  db->exec("INSERT INTO schema_migrations (version, description, applied_at_ms) VALUES (99, 'from the future', 0)");
  db.reset();
  try {
    Database::open(path);
    FAIL() << "a newer schema must be refused";
  } catch (const DbError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("newer"), std::string::npos) << what;
    EXPECT_NE(what.find("99"), std::string::npos) << what;
    EXPECT_NE(what.find(path), std::string::npos) << what;
  }
}

TEST(DatabaseOpen, MissingDirectoryGivesAnErrorNamingThePath) {
  const std::string bad = "/nonexistent-navcal-dir/deeper/navcal.db";
  try {
    Database::open(bad);
    FAIL() << "opening in a missing directory must fail";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    EXPECT_NE(e.code(), 0);
  }
}

TEST(DatabaseOpen, FileThatIsNotADatabaseIsRefused) {
  TempDir dir;
  const auto p = dir.file("junk.db");
  {
    std::FILE* f = std::fopen(p.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    const std::string junk(4096, 'x');
    std::fwrite(junk.data(), 1, junk.size(), f);
    std::fclose(f);
  }
  try {
    Database::open(p);
    FAIL() << "a non-database file must be refused";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}

TEST(DatabaseOpen, InMemoryDatabaseIsMigrated) {
  auto db = Database::open(":memory:");
  EXPECT_EQ(db->schema_version(), Database::latest_schema_version());
  EXPECT_GT(JobRepository(db).create("st1", "{}", "t"), 0);
}

TEST_F(DatabaseTest, StatementBindsOneBasedAndReadsZeroBasedColumns) {
  auto st = db->prepare("SELECT ?1, ?2, ?3, ?4, ?5");
  const std::uint8_t blob[] = {0, 1, 2, 255};
  st.bind(1, std::int64_t{-7}).bind(2, 2.5).bind(3, "text").bind_blob(4, blob, sizeof blob).bind_null(5);
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.col_int(0), -7);
  EXPECT_EQ(st.col_double(1), 2.5);
  EXPECT_EQ(st.col_text(2), "text");
  EXPECT_EQ(st.col_blob(3), (std::vector<std::uint8_t>{0, 1, 2, 255}));
  EXPECT_TRUE(st.col_is_null(4));
  EXPECT_FALSE(st.step());
  // Reset keeps the bindings, as in SQLite.
  st.reset();
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.col_int(0), -7);
}

TEST_F(DatabaseTest, EmptyTextAndBlobStayEmptyNotNull) {
  auto st = db->prepare("SELECT ?1 IS NULL, length(?1), ?2 IS NULL, length(?2)");
  st.bind(1, std::string_view{}).bind_blob(2, nullptr, 0);
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.col_int(0), 0);
  EXPECT_EQ(st.col_int(1), 0);
  EXPECT_EQ(st.col_int(2), 0);
  EXPECT_EQ(st.col_int(3), 0);
}

TEST_F(DatabaseTest, SqlErrorsBecomeDbErrorsWithSqliteMessage) {
  try {
    db->prepare("SELEC 1");
    FAIL();
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("syntax error"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("SELEC 1"), std::string::npos) << e.what();
  }
  auto st = db->prepare("SELECT ?");
  EXPECT_THROW(st.bind(2, std::int64_t{1}), DbError) << "bind index beyond the parameters";
  EXPECT_THROW(st.bind(0, std::int64_t{1}), DbError) << "bind indices are 1-based";
  EXPECT_THROW((void)st.col_int(0), DbError) << "no current row";
  st.bind(1, 1);
  ASSERT_TRUE(st.step());
  EXPECT_THROW((void)st.col_int(1), DbError) << "column beyond the result";
  EXPECT_THROW(db->prepare("SELECT 1; SELECT 2"), DbError) << "a second statement would be ignored silently";
  EXPECT_THROW(db->exec("INSERT INTO no_such_table VALUES (1)"), DbError);
}

TEST_F(DatabaseTest, ConstraintErrorsCarryTheExtendedCode) {
  JobRepository jobs(db);
  try {
    SampleStore(db).append_imu(12345, "imu", make_block(0, 2));
    FAIL() << "a block for a job that does not exist";
  } catch (const DbError& e) {
    EXPECT_EQ(e.code(), 787) << "SQLITE_CONSTRAINT_FOREIGNKEY; " << e.what();
    EXPECT_NE(std::string(e.what()).find("job 12345"), std::string::npos) << "says what it was doing: " << e.what();
    EXPECT_NE(std::string(e.what()).find("FOREIGN KEY"), std::string::npos) << e.what();
  }
}

TEST_F(DatabaseTest, TransactionRollsBackUnlessCommitted) {
  JobRepository jobs(db);
  {
    Database::Transaction tx(*db);
    jobs.create("st1", "{}", "a");
  }
  EXPECT_TRUE(jobs.list(10).empty());
  {
    Database::Transaction tx(*db);
    jobs.create("st1", "{}", "a");
    tx.commit();
    EXPECT_THROW(tx.commit(), DbError);
  }
  EXPECT_EQ(jobs.list(10).size(), 1u);
}

TEST_F(DatabaseTest, NestedTransactionsAreSavepoints) {
  JobRepository jobs(db);
  {
    Database::Transaction outer(*db);
    jobs.create("st1", "{}", "kept");
    {
      Database::Transaction inner(*db);
      jobs.create("st1", "{}", "dropped");
    }
    {
      Database::Transaction inner(*db);
      jobs.create("st1", "{}", "kept too");
      inner.commit();
    }
    // A repository that opens its own transaction works inside ours.
    AuditLog(db).append("t", "nested", "inside an outer transaction");
    outer.commit();
  }
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM audit_log"), 1);
  EXPECT_TRUE(AuditLog(db).verify());
  const auto all = jobs.list(10);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].created_by, "kept too");
  EXPECT_EQ(all[1].created_by, "kept");
}

TEST_F(DatabaseTest, AStatementHeldByThisThreadDoesNotBlockItsOwnRepositoryCalls) {
  // Guards the recursive lock: holding a Statement and calling a repository
  // (which prepares statements and a transaction) on the same thread must not deadlock.
  auto held = db->prepare("SELECT COUNT(*) FROM jobs");
  ASSERT_TRUE(held.step());
  JobRepository jobs(db);
  const auto id = jobs.create("st1", "{}", "a");
  AuditLog(db).append("a", "job.create", std::to_string(id));
  EXPECT_TRUE(jobs.get(id).has_value());
}

}  // namespace
}  // namespace navcal::db::test
