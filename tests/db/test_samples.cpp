// The raw IMU record store.
#include "test_support.hpp"

namespace navcal::db::test {
namespace {

class SamplesTest : public DbTest {
 protected:
  std::int64_t job = JobRepository(db).create("st1", "{}", "a");
  SampleStore store{db};
};

TEST_F(SamplesTest, BlockRoundTripsBitExactlyIncludingNaNTemperature) {
  const auto block = make_block(1'400'000'000'000'000'000, 64);
  ASSERT_TRUE(std::isnan(block[1].temperature_c));
  const auto id = store.append_imu(job, "imu", block);
  EXPECT_GT(id, 0);
  const auto back = store.read_imu(job, "imu", std::numeric_limits<std::int64_t>::min(),
                                   std::numeric_limits<std::int64_t>::max());
  ASSERT_EQ(back.size(), block.size());
  for (std::size_t i = 0; i < block.size(); ++i) EXPECT_TRUE(bit_equal(back[i], block[i])) << i;
  EXPECT_TRUE(std::isnan(back[1].temperature_c));
  EXPECT_TRUE(std::signbit(back[2].gyro_radps.x())) << "-0.0 stays negative zero";
}

TEST_F(SamplesTest, PayloadIsTheDocumentedColumnarLayout) {
  // Guards the format a third party relies on (repositories.hpp): version byte,
  // then each column for all samples, little-endian.
  const auto block = make_block(1000, 3);
  store.append_imu(job, "imu", block);
  auto st = db->prepare("SELECT n, payload, t_first_ns, t_last_ns, seq FROM imu_blocks");
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.col_int(0), 3);
  EXPECT_EQ(st.col_int(2), block.front().device_time_ns);
  EXPECT_EQ(st.col_int(3), block.back().device_time_ns);
  EXPECT_EQ(st.col_int(4), 0);
  const auto p = st.col_blob(1);
  ASSERT_EQ(p.size(), 1u + 80u * 3u);
  EXPECT_EQ(p[0], 1);
  auto u64 = [&](std::size_t off) {
    std::uint64_t v = 0;
    for (int k = 0; k < 8; ++k) v |= std::uint64_t{p[off + k]} << (8 * k);
    return v;
  };
  auto column = [&](int c, int i) { return u64(1 + 8 * (3 * c + i)); };
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(static_cast<std::int64_t>(column(0, i)), block[i].device_time_ns);
    EXPECT_EQ(static_cast<std::int64_t>(column(1, i)), block[i].host_steady_ns);
    EXPECT_EQ(static_cast<std::int64_t>(column(2, i)), block[i].host_system_ns);
    EXPECT_TRUE(same_bits(std::bit_cast<double>(column(3, i)), block[i].gyro_radps.x()));
    EXPECT_TRUE(same_bits(std::bit_cast<double>(column(5, i)), block[i].gyro_radps.z()));
    EXPECT_TRUE(same_bits(std::bit_cast<double>(column(6, i)), block[i].accel_mps2.x()));
    EXPECT_TRUE(same_bits(std::bit_cast<double>(column(9, i)), block[i].temperature_c));
  }
}

TEST_F(SamplesTest, ReadsByTimeRangeAcrossBlockBoundaries) {
  // Three contiguous blocks of 10 samples, 10 ms apart: samples 0…29.
  std::vector<core::ImuSample> all;
  for (int b = 0; b < 3; ++b) {
    auto block = make_block(b * 100'000'000, 10, 10'000'000, b);
    store.append_imu(job, "imu", block);
    all.insert(all.end(), block.begin(), block.end());
  }
  auto expect_slice = [&](core::GpsTimeNs t0, core::GpsTimeNs t1, std::size_t first, std::size_t count) {
    const auto got = store.read_imu(job, "imu", t0, t1);
    ASSERT_EQ(got.size(), count) << "[" << t0 << ", " << t1 << "]";
    for (std::size_t i = 0; i < count; ++i) EXPECT_TRUE(bit_equal(got[i], all[first + i]));
  };
  expect_slice(70'000'000, 230'000'000, 7, 17);   // bounds inclusive, spans all three blocks
  expect_slice(95'000'000, 105'000'000, 10, 1);   // only block 2's first sample
  expect_slice(90'000'000, 100'000'000, 9, 2);    // the two samples either side of a boundary
  expect_slice(20'000'000, 40'000'000, 2, 3);     // inside one block
  expect_slice(0, 290'000'000, 0, 30);
  expect_slice(-100, -1, 0, 0);                   // before the record
  expect_slice(290'000'001, 1'000'000'000, 0, 0); // after it
  expect_slice(200'000'000, 100'000'000, 0, 0);   // t1 < t0
}

TEST_F(SamplesTest, BlockSpanCoversDeviceTimeThatStepsBack) {
  // A terminal re-syncing its clock: device time jumps back inside a block.
  auto block = make_block(0, 4, 100);
  block[0].device_time_ns = 100;
  block[1].device_time_ns = 200;
  block[2].device_time_ns = 50;
  block[3].device_time_ns = 300;
  store.append_imu(job, "imu", block);
  const auto got = store.read_imu(job, "imu", 40, 60);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_TRUE(bit_equal(got[0], block[2]));
  const auto ordered = store.read_imu(job, "imu", 0, 1000);
  ASSERT_EQ(ordered.size(), 4u);
  EXPECT_EQ(ordered[2].device_time_ns, 50) << "stored order, not time order";
}

TEST_F(SamplesTest, StreamsAndJobsAreSeparate) {
  const auto other = JobRepository(db).create("st2", "{}", "b");
  store.append_imu(job, "imu", make_block(0, 5));
  store.append_imu(job, "reference", make_block(0, 7));
  store.append_imu(other, "imu", make_block(0, 3));
  store.append_imu(job, "imu", make_block(1'000'000'000, 6));
  EXPECT_EQ(store.count_imu(job, "imu"), 11);
  EXPECT_EQ(store.count_imu(job, "reference"), 7);
  EXPECT_EQ(store.count_imu(other, "imu"), 3);
  EXPECT_EQ(store.count_imu(job, "none"), 0);
  EXPECT_EQ(store.read_imu(job, "reference", 0, 1'000'000'000'000).size(), 7u);
  // Seqs count per stream from 0.
  auto st = db->prepare("SELECT seq FROM imu_blocks WHERE job_id = ? AND stream = 'imu' ORDER BY seq");
  st.bind(1, job);
  std::vector<std::int64_t> seqs;
  while (st.step()) seqs.push_back(st.col_int(0));
  EXPECT_EQ(seqs, (std::vector<std::int64_t>{0, 1}));
}

TEST_F(SamplesTest, BadAppendsAreRefused) {
  EXPECT_THROW(store.append_imu(job, "imu", {}), DbError);
  EXPECT_THROW(store.append_imu(job, "", make_block(0, 1)), DbError);
  EXPECT_THROW(store.append_imu(job + 99, "imu", make_block(0, 1)), DbError);
  EXPECT_EQ(store.count_imu(job, "imu"), 0);
}

/// SHA-256 of the job's record computed here, from the SQL table and the layout
/// documented in repositories.hpp, without the library's hashing code.
std::string recompute_record_hash(Database& db, std::int64_t job) {
  crypto_hash_sha256_state h;
  crypto_hash_sha256_init(&h);
  auto le = [&](std::uint64_t v, int bytes) {
    unsigned char b[8];
    for (int k = 0; k < bytes; ++k) b[k] = static_cast<unsigned char>(v >> (8 * k));
    crypto_hash_sha256_update(&h, b, static_cast<unsigned long long>(bytes));
  };
  auto st = db.prepare("SELECT stream, seq, payload FROM imu_blocks WHERE job_id = ? ORDER BY stream, seq");
  st.bind(1, job);
  while (st.step()) {
    const auto stream = st.col_text(0);
    const auto payload = st.col_blob(2);
    le(stream.size(), 4);
    crypto_hash_sha256_update(&h, reinterpret_cast<const unsigned char*>(stream.data()), stream.size());
    le(static_cast<std::uint64_t>(st.col_int(1)), 8);
    le(payload.size(), 8);
    crypto_hash_sha256_update(&h, payload.data(), payload.size());
  }
  unsigned char out[crypto_hash_sha256_BYTES];
  crypto_hash_sha256_final(&h, out);
  return hex(out, sizeof out);
}

TEST_F(SamplesTest, RecordHashFollowsTheDocumentedLayoutAndIsStable) {
  EXPECT_EQ(store.record_hash(job), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855")
      << "no blocks: SHA-256 of nothing";
  store.append_imu(job, "imu", make_block(0, 20));
  store.append_imu(job, "reference", make_block(0, 20, 5'000'000, 3));
  store.append_imu(job, "imu", make_block(200'000'000, 20));
  const auto h1 = store.record_hash(job);
  EXPECT_EQ(h1.size(), 64u);
  EXPECT_EQ(h1, recompute_record_hash(*db, job));

  reopen();
  SampleStore again(db);
  EXPECT_EQ(again.record_hash(job), h1) << "stable across reopen";

  again.append_imu(job, "imu", make_block(400'000'000, 1));
  const auto h2 = again.record_hash(job);
  EXPECT_NE(h2, h1) << "a new block changes the hash";
  EXPECT_EQ(h2, recompute_record_hash(*db, job));

  const auto other = JobRepository(db).create("st1", "{}", "a");
  again.append_imu(other, "imu", make_block(0, 3));
  EXPECT_EQ(again.record_hash(job), h2) << "another job's blocks do not count";
}

TEST_F(SamplesTest, EvidenceTablesRefuseUpdateAndDelete) {
  store.append_imu(job, "imu", make_block(0, 2));
  StepRow s;
  s.job_id = job;
  s.seq = 1;
  StepRepository(db).add(s);
  ResultRow r;
  r.job_id = job;
  r.item = "scale_factor";
  r.quantity = "K";
  r.value = 1.0;
  ResultRepository(db).add({r});
  AuditLog(db).append("a", "job.create", "1");

  using namespace std::string_literals;
  for (const std::string& table : {"imu_blocks"s, "job_steps"s, "results"s, "audit_log"s}) {
    const std::string key = table == "audit_log" ? "seq" : "id";
    for (const std::string& sql : {"UPDATE " + table + " SET " + key + " = " + key + " + 1000",
                                  "DELETE FROM " + table}) {
      try {
        db->exec(sql);
        ADD_FAILURE() << sql << " was allowed";
      } catch (const DbError& e) {
        EXPECT_NE(std::string(e.what()).find("append-only"), std::string::npos) << e.what();
      }
    }
    EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM " + table), 1) << table;
  }
  EXPECT_EQ(store.count_imu(job, "imu"), 2);
}

}  // namespace
}  // namespace navcal::db::test
