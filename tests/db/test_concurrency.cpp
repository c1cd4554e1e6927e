// Threads sharing one Database, and two connections on one file.
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <future>
#include <thread>

#include "test_support.hpp"

namespace navcal::db::test {
namespace {

using namespace std::chrono_literals;

/// Runs `body`; a hang (a deadlock) fails the test and ends the process, since
/// stuck threads cannot be joined.
template <class F>
void within(std::chrono::seconds limit, F body) {
  auto done = std::async(std::launch::async, body);
  if (done.wait_for(limit) != std::future_status::ready) {
    ADD_FAILURE() << "did not finish within " << limit.count() << " s: deadlock?";
    std::_Exit(1);
  }
  done.get();  // rethrows a failure from the body
}

using ConcurrencyTest = DbTest;

TEST_F(ConcurrencyTest, TwoThreadsAppendThroughOneDatabase) {
  const auto job = JobRepository(db).create("st1", "{}", "a");
  constexpr int kBlocks = 150;
  constexpr int kPerBlock = 20;
  std::atomic<int> errors{0};
  within(60s, [&] {
    auto writer = [&](const std::string& own, int salt) {
      try {
        SampleStore store(db);
        AuditLog log(db);
        JobRepository jobs(db);
        for (int b = 0; b < kBlocks; ++b) {
          const auto t0 = static_cast<core::GpsTimeNs>(b) * kPerBlock * 10'000'000;
          store.append_imu(job, own, make_block(t0, kPerBlock, 10'000'000, salt));
          store.append_imu(job, "shared", make_block(t0, kPerBlock, 10'000'000, salt));
          if (b % 10 == 0) {
            log.append(own, "block", std::to_string(b));
            jobs.set_progress(job, b / double(kBlocks), own);
            (void)store.read_imu(job, own, 0, t0);
            (void)store.record_hash(job);
          }
        }
      } catch (const std::exception& e) {
        ++errors;
        ADD_FAILURE() << own << ": " << e.what();
      }
    };
    std::thread a(writer, "a", 1);
    std::thread b(writer, "b", 2);
    a.join();
    b.join();
  });
  ASSERT_EQ(errors.load(), 0);
  SampleStore store(db);
  EXPECT_EQ(store.count_imu(job, "a"), kBlocks * kPerBlock);
  EXPECT_EQ(store.count_imu(job, "b"), kBlocks * kPerBlock);
  EXPECT_EQ(store.count_imu(job, "shared"), 2 * kBlocks * kPerBlock);
  // Each stream's seqs are exactly 0…n−1: no block lost, none numbered twice.
  for (const char* stream : {"a", "b", "shared"}) {
    auto st = db->prepare("SELECT COUNT(*), MIN(seq), MAX(seq), COUNT(DISTINCT seq) FROM imu_blocks WHERE stream = ?");
    st.bind(1, stream);
    ASSERT_TRUE(st.step());
    const auto n = st.col_int(0);
    EXPECT_EQ(st.col_int(1), 0) << stream;
    EXPECT_EQ(st.col_int(2), n - 1) << stream;
    EXPECT_EQ(st.col_int(3), n) << stream;
  }
  // The payloads decode to what each thread wrote.
  const auto a = store.read_imu(job, "a", 0, std::numeric_limits<std::int64_t>::max());
  ASSERT_EQ(a.size(), std::size_t{kBlocks * kPerBlock});
  const auto first = make_block(0, kPerBlock, 10'000'000, 1);
  for (int i = 0; i < kPerBlock; ++i) EXPECT_TRUE(bit_equal(a[i], first[i]));
  EXPECT_TRUE(AuditLog(db).verify()) << "concurrent appends did not fork the chain";
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM audit_log"), 2 * (kBlocks / 10));
}

TEST_F(ConcurrencyTest, AnotherThreadsWritesStayOutOfMyTransaction) {
  // Guards the Transaction's lock: without it, thread B's insert would run
  // inside A's transaction and vanish with A's rollback.
  JobRepository jobs(db);
  std::promise<void> began;
  std::atomic<bool> b_done{false};
  within(30s, [&] {
    std::thread b;
    {
      Database::Transaction tx(*db);
      jobs.create("st1", "{}", "a-rolled-back");
      b = std::thread([&] {
        JobRepository(db).create("st1", "{}", "b");  // waits for A's transaction
        b_done = true;
      });
      std::this_thread::sleep_for(50ms);
      EXPECT_FALSE(b_done.load()) << "B wrote while A's transaction was open";
    }  // rolled back
    b.join();
  });
  const auto all = jobs.list(10);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].created_by, "b");
}

TEST_F(ConcurrencyTest, TwoConnectionsOnOneFileShareTheRecord) {
  auto db2 = Database::open(path);
  const auto job = JobRepository(db).create("st1", "{}", "a");
  constexpr int kBlocks = 60;
  within(60s, [&] {
    auto writer = [&](std::shared_ptr<Database> conn, int salt) {
      SampleStore store(conn);
      AuditLog log(conn);
      for (int b = 0; b < kBlocks; ++b) {
        store.append_imu(job, "imu", make_block(b * 1'000'000'000LL, 10, 1'000, salt));
        if (b % 6 == 0) log.append("conn" + std::to_string(salt), "block", std::to_string(b));
      }
    };
    auto fa = std::async(std::launch::async, writer, db, 1);
    auto fb = std::async(std::launch::async, writer, db2, 2);
    fa.get();
    fb.get();
  });
  EXPECT_EQ(SampleStore(db).count_imu(job, "imu"), 2 * kBlocks * 10);
  EXPECT_EQ(SampleStore(db).record_hash(job), SampleStore(db2).record_hash(job));
  EXPECT_EQ(scalar(*db, "SELECT COUNT(DISTINCT seq) FROM imu_blocks"), 2 * kBlocks);
  EXPECT_TRUE(AuditLog(db2).verify());
}

TEST_F(ConcurrencyTest, AReaderBesideReadsWhileTheOwnConnectionIsHeld) {
  const auto job = JobRepository(db).create("st1", "{}", "a");
  SampleStore(db).append_imu(job, "imu", make_block(0, 50, 1'000, 1));
  const auto reader = Database::reader_beside(db);
  ASSERT_NE(reader.get(), db.get()) << "a file database gets a second connection";
  within(60s, [&] {
    // A Statement holds its connection: while one is open on `db` in this
    // thread, another thread reads through the reader beside it, and the
    // record appended on `db` is what it reads.
    auto held = db->prepare("SELECT COUNT(*) FROM imu_blocks");
    auto read = std::async(std::launch::async, [&] { return SampleStore(reader).count_imu(job, "imu"); });
    ASSERT_EQ(read.wait_for(20s), std::future_status::ready) << "the reader waited for the other connection's statement";
    EXPECT_EQ(read.get(), 50);
    EXPECT_TRUE(held.step());
  });
  auto memory = Database::open(":memory:");
  EXPECT_EQ(Database::reader_beside(memory).get(), memory.get()) << "no other connection sees an in-memory database";
}

}  // namespace
}  // namespace navcal::db::test
