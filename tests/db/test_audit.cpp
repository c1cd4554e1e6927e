// The hash-chained audit log.
#include "test_support.hpp"

namespace navcal::db::test {
namespace {

class AuditTest : public DbTest {
 protected:
  AuditLog log{db};
  void fill() {
    log.append("alice", "job.create", R"({"job":1})");
    log.append("bob", "job.approve", "");
    log.append("system", "job.interrupted", "jobs 3, 4 — 中文 detail");
    log.append("alice", "certificate.issue", "NC-2024-0001");
  }
};

TEST_F(AuditTest, EmptyLogVerifies) { EXPECT_TRUE(log.verify()); }

TEST_F(AuditTest, ChainFollowsTheDocumentedLayout) {
  fill();
  EXPECT_TRUE(log.verify());
  reopen();
  EXPECT_TRUE(AuditLog(db).verify());
  // Recompute every link from the stored columns, as an outside reviewer would.
  auto st = db->prepare("SELECT seq, time_ms, actor, action, detail, prev_hash, hash FROM audit_log ORDER BY seq");
  std::array<unsigned char, 32> prev{};
  std::int64_t seq = 0;
  while (st.step()) {
    EXPECT_EQ(st.col_int(0), ++seq);
    EXPECT_EQ(st.col_text(5), hex(prev.data(), prev.size()));
    crypto_hash_sha256_state h;
    crypto_hash_sha256_init(&h);
    crypto_hash_sha256_update(&h, prev.data(), prev.size());
    auto le = [&](std::uint64_t v, int bytes) {
      unsigned char b[8];
      for (int k = 0; k < bytes; ++k) b[k] = static_cast<unsigned char>(v >> (8 * k));
      crypto_hash_sha256_update(&h, b, static_cast<unsigned long long>(bytes));
    };
    le(static_cast<std::uint64_t>(st.col_int(1)), 8);
    for (int c : {2, 3, 4}) {
      const auto text = st.col_text(c);
      le(text.size(), 4);
      crypto_hash_sha256_update(&h, reinterpret_cast<const unsigned char*>(text.data()), text.size());
    }
    crypto_hash_sha256_final(&h, prev.data());
    EXPECT_EQ(st.col_text(6), hex(prev.data(), prev.size()));
  }
  EXPECT_EQ(seq, 4);
}

TEST_F(AuditTest, DetectsAnEditedRow) {
  fill();
  db->exec("DROP TRIGGER audit_log_append_only_update");
  db->exec("UPDATE audit_log SET detail = 'NC-2024-0002' WHERE seq = 4");
  EXPECT_FALSE(log.verify());
}

TEST_F(AuditTest, DetectsAnEditedTimestamp) {
  fill();
  db->exec("DROP TRIGGER audit_log_append_only_update");
  db->exec("UPDATE audit_log SET time_ms = time_ms + 1 WHERE seq = 2");
  EXPECT_FALSE(log.verify());
}

TEST_F(AuditTest, DetectsARemovedRow) {
  fill();
  db->exec("DROP TRIGGER audit_log_append_only_delete");
  db->exec("DELETE FROM audit_log WHERE seq = 2");
  EXPECT_FALSE(log.verify());
}

TEST_F(AuditTest, DetectsRowsCutFromTheEnd) {
  fill();
  db->exec("DROP TRIGGER audit_log_append_only_delete");
  db->exec("DELETE FROM audit_log WHERE seq = 4");
  EXPECT_FALSE(log.verify());
}

TEST_F(AuditTest, TriggersRefuseEditsAndTheChainStaysValid) {
  fill();
  EXPECT_THROW(db->exec("UPDATE audit_log SET actor = 'mallory'"), DbError);
  EXPECT_THROW(db->exec("DELETE FROM audit_log WHERE seq = 1"), DbError);
  EXPECT_TRUE(log.verify());
}

}  // namespace
}  // namespace navcal::db::test
