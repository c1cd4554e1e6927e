// The raw IMU record store.
#include "test_support.hpp"

#include <cstring>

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
/// With `only`, the blocks of that stream alone.
std::string recompute_record_hash(Database& db, std::int64_t job, const std::string& only = "") {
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
    if (!only.empty() && stream != only) continue;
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

std::vector<core::NavEpoch> make_nav(core::GpsTimeNs t0, int n) {
  std::vector<core::NavEpoch> out;
  for (int i = 0; i < n; ++i) {
    core::NavEpoch e;
    e.t = t0 + i * 10'000'000LL;
    e.lat_rad = 0.6964 + 1e-9 * i;
    e.lon_rad = 2.0315 - 1e-9 * i;
    e.height_m = 50.0 + 0.001 * i;
    e.v_enu_mps = {0.1 * i, -0.2, 0.0};
    e.heading_rad = 0.5;
    e.pitch_rad = i == 1 ? core::NavEpoch::kNaN : 0.01;
    e.roll_rad = -0.0;
    e.solution = i % 2 ? core::NavSolution::InertialOnly : core::NavSolution::RtkFixed;
    e.satellites = i == 2 ? -1 : 12;
    e.host_steady_ns = 1000 + i;
    e.host_system_ns = 2000 + i;
    out.push_back(e);
  }
  return out;
}

TEST_F(SamplesTest, NavigationEpochsRoundTripBitExactly) {
  const auto block = make_nav(1'400'000'000'000'000'000, 50);
  store.append_nav(job, "terminal.nav", block);
  const auto back = store.read_nav(job, "terminal.nav", block[10].t, block[19].t);
  ASSERT_EQ(back.size(), 10u);
  for (std::size_t i = 0; i < back.size(); ++i) {
    const auto& a = back[i];
    const auto& b = block[i + 10];
    EXPECT_EQ(a.t, b.t);
    EXPECT_EQ(std::memcmp(&a.lat_rad, &b.lat_rad, sizeof(double)), 0);
    EXPECT_EQ(a.v_enu_mps.x(), b.v_enu_mps.x());
    EXPECT_EQ(a.solution, b.solution);
    EXPECT_EQ(a.satellites, b.satellites);
    EXPECT_EQ(a.host_system_ns, b.host_system_ns);
  }
  const auto all = store.read_nav(job, "terminal.nav", 0, std::numeric_limits<std::int64_t>::max());
  ASSERT_EQ(all.size(), 50u);
  EXPECT_TRUE(std::isnan(all[1].pitch_rad));
  EXPECT_TRUE(std::signbit(all[0].roll_rad));
  EXPECT_EQ(all[2].satellites, -1);
  EXPECT_EQ(store.count(job, "terminal.nav"), 50);
}

TEST_F(SamplesTest, AStreamIsReadOnlyAsTheKindItHolds) {
  store.append_nav(job, "terminal.nav", make_nav(1000, 3));
  store.append_imu(job, "terminal.imu", make_block(1000, 3));
  try {
    store.read_imu(job, "terminal.nav", 0, 1'000'000'000'000);
    FAIL() << "navigation epochs read as IMU samples";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("navigation epochs"), std::string::npos) << e.what();
  }
  EXPECT_THROW(store.read_nav(job, "terminal.imu", 0, 1'000'000'000'000), DbError);
  EXPECT_THROW(store.read_events(job, "terminal.imu"), DbError);
}

TEST_F(SamplesTest, EventsRoundTripAndTheRecordHashCoversEveryStream) {
  const std::vector<SampleStore::Event> ev = {{100, R"({"prompt":"appearance.case","text":"外壳完好"})"},
                                              {250, R"({"answer":"pass","remark":""})"}};
  const auto h0 = store.record_hash(job);
  store.append_events(job, "operator", ev);
  const auto h1 = store.record_hash(job);
  EXPECT_NE(h0, h1);
  EXPECT_EQ(h1, recompute_record_hash(*db, job)) << "the documented layout covers event blocks";
  store.append_nav(job, "terminal.nav", make_nav(1000, 4));
  const auto h2 = store.record_hash(job);
  EXPECT_NE(h1, h2);
  EXPECT_EQ(h2, recompute_record_hash(*db, job));
  const auto back = store.read_events(job, "operator");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].t_ns, 100);
  EXPECT_EQ(back[0].json, ev[0].json);
  EXPECT_EQ(back[1].json, ev[1].json);
  const auto digest = store.digest(job);
  EXPECT_EQ(digest.record_sha256, h2) << "one pass gives the record's hash";
  ASSERT_EQ(digest.streams.size(), 2u);
  EXPECT_EQ(digest.streams[0].name, "operator");
  EXPECT_EQ(digest.streams[0].sha256, recompute_record_hash(*db, job, "operator")) << "a stream's hash: its blocks alone";
  EXPECT_EQ(digest.streams[1].name, "terminal.nav");
  EXPECT_EQ(digest.streams[1].sha256, recompute_record_hash(*db, job, "terminal.nav"));
  EXPECT_NE(digest.streams[0].sha256, digest.streams[1].sha256);
  const auto streams = store.streams(job);
  ASSERT_EQ(streams.size(), 2u);
  EXPECT_EQ(streams[0].name, "operator");
  EXPECT_EQ(streams[0].count, 2);
  EXPECT_EQ(streams[1].name, "terminal.nav");
  EXPECT_EQ(streams[1].count, 4);
  EXPECT_EQ(streams[0].kind, SampleStore::StreamKind::Events);
  EXPECT_EQ(streams[1].kind, SampleStore::StreamKind::Nav);
  EXPECT_EQ(store.latest_time_ns(job, "operator"), 250);
  EXPECT_EQ(store.latest_time_ns(job, "terminal.nav"), make_nav(1000, 4).back().t);
  EXPECT_EQ(store.latest_time_ns(job, "simulator.truth"), 0) << "no such stream";
  EXPECT_EQ(store.latest_time_ns(job + 1, "operator"), 0) << "another job's";
}

TEST_F(SamplesTest, PromptsAreAskedOnceAndAnsweredOnce) {
  PromptRepository prompts(db);
  prompts.ask(prompt_row(job, "appearance.case", "Case intact?"));
  prompts.ask(prompt_row(job, "appearance.case", "asked again on resume"));
  prompts.ask(prompt_row(job, "appearance.label", "Label legible?"));
  auto all = prompts.for_job(job);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].text, "Case intact?") << "a second ask keeps the first";
  EXPECT_FALSE(all[0].answered);
  EXPECT_TRUE(prompts.answer(job, "appearance.case", "fail", "dent on the left side", "olga"));
  EXPECT_FALSE(prompts.answer(job, "appearance.case", "pass", "", "mallory")) << "answered once";
  EXPECT_FALSE(prompts.answer(job, "no.such", "pass", "", "olga"));
  const auto p = prompts.get(job, "appearance.case");
  ASSERT_TRUE(p.has_value());
  EXPECT_TRUE(p->answered);
  EXPECT_EQ(p->answer, "fail");
  EXPECT_EQ(p->remark, "dent on the left side");
  EXPECT_EQ(p->answered_by, "olga");
  EXPECT_THROW(db->exec("UPDATE prompts SET answer = 'pass' WHERE id = 'appearance.case'"), DbError);
  EXPECT_THROW(db->exec("DELETE FROM prompts"), DbError);
}

}  // namespace
}  // namespace navcal::db::test
