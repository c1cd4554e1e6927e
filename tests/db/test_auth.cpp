// Users, tokens, sessions and the server secret.
#include <atomic>
#include <thread>

#include "test_support.hpp"

namespace navcal::db::test {
namespace {

class AuthTest : public DbTest {
 protected:
  AuthRepository auth{db};
};

TEST_F(AuthTest, UsersAreUniqueByUsername) {
  EXPECT_EQ(auth.count_users(), 0);
  const auto id = auth.add_user("alice", "$argon2id$v=19$m=65536,t=2,p=1$x$y", "admin");
  const auto u = auth.user_by_name("alice");
  ASSERT_TRUE(u.has_value());
  EXPECT_EQ(u->id, id);
  EXPECT_EQ(u->username, "alice");
  EXPECT_EQ(u->password_hash, "$argon2id$v=19$m=65536,t=2,p=1$x$y");
  EXPECT_EQ(u->role, "admin");
  EXPECT_EQ(auth.user_by_id(id)->username, "alice");
  EXPECT_FALSE(auth.user_by_name("bob").has_value());
  EXPECT_FALSE(auth.user_by_id(id + 1).has_value());
  try {
    auth.add_user("alice", "other", "operator");
    FAIL() << "duplicate username";
  } catch (const DbError& e) {
    EXPECT_STREQ(e.what(), "user 'alice' exists");
  }
  auth.add_user("bob", "h", "reviewer");
  EXPECT_EQ(auth.count_users(), 2);
  EXPECT_THROW(auth.add_user("carol", "h", "superuser"), DbError);
  EXPECT_THROW(auth.add_user("", "h", "operator"), DbError);
}

TEST_F(AuthTest, TokensAreFoundByHashAndCanBeRevoked) {
  const auto id = auth.add_token("LIMS", "operator", "ab12");
  auto t = auth.token_by_hash("ab12");
  ASSERT_TRUE(t.has_value());
  EXPECT_EQ(t->id, id);
  EXPECT_EQ(t->name, "LIMS");
  EXPECT_EQ(t->role, "operator");
  EXPECT_EQ(t->token_hash, "ab12");
  EXPECT_GT(t->created_at_ms, 0);
  EXPECT_FALSE(t->revoked);
  EXPECT_FALSE(auth.token_by_hash("ab13").has_value());
  EXPECT_THROW(auth.add_token("again", "operator", "ab12"), DbError);
  auth.revoke_token(id);
  EXPECT_TRUE(auth.token_by_hash("ab12")->revoked);
  EXPECT_THROW(auth.revoke_token(id + 1), DbError);
}

TEST_F(AuthTest, RevokingATokenKeepsTheFirstRevocationTime) {
  const auto id = auth.add_token("LIMS", "operator", "ab12");
  EXPECT_EQ(auth.token_by_id(id)->revoked_at_ms, 0);
  auth.revoke_token(id);
  const auto at = auth.token_by_id(id)->revoked_at_ms;
  EXPECT_GT(at, 0);
  db->exec("UPDATE tokens SET revoked_at_ms = 5 WHERE id = " + std::to_string(id));
  auth.revoke_token(id);
  EXPECT_EQ(auth.token_by_id(id)->revoked_at_ms, 5) << "a second revocation does not move the time";
  EXPECT_FALSE(auth.token_by_id(id + 1).has_value());
}

TEST_F(AuthTest, UsersAndTokensAreListedNewestFirstByPage) {
  std::vector<std::int64_t> users, tokens;
  for (int i = 0; i < 5; ++i) {
    users.push_back(auth.add_user("user" + std::to_string(i), "h", "operator"));
    tokens.push_back(auth.add_token("token" + std::to_string(i), "operator", "hash" + std::to_string(i)));
  }
  auto page = auth.list_users(2);
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].id, users[4]);
  EXPECT_EQ(page[1].id, users[3]);
  page = auth.list_users(2, page[1].id);
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].id, users[2]);
  page = auth.list_users(10, users[1]);
  ASSERT_EQ(page.size(), 1u);
  EXPECT_EQ(page[0].username, "user0");
  EXPECT_GT(page[0].created_at_ms, 0);
  const auto t = auth.list_tokens(3, tokens[4]);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t[0].id, tokens[3]);
  EXPECT_EQ(t[2].id, tokens[1]);
  EXPECT_EQ(t[2].name, "token1");
}

// Guards the revocation rules: sessions end with the user, and the last admin
// who is not revoked stays.
TEST_F(AuthTest, RevokingAUserEndsTheirSessionsButNeverTheLastAdmin) {
  const auto root = auth.add_user("root", "h", "admin");
  const auto bob = auth.add_user("bob", "h", "operator");
  const auto carol = auth.add_user("carol", "h", "admin");
  auth.add_session({"bob-1", bob, "c", std::numeric_limits<std::int64_t>::max()});
  auth.add_session({"bob-2", bob, "c", std::numeric_limits<std::int64_t>::max()});
  auth.add_session({"root-1", root, "c", std::numeric_limits<std::int64_t>::max()});
  EXPECT_EQ(auth.revoke_user(bob), AuthRepository::UserRevocation::revoked);
  EXPECT_TRUE(auth.user_by_id(bob)->revoked);
  EXPECT_GT(auth.user_by_id(bob)->revoked_at_ms, 0);
  EXPECT_FALSE(auth.session("bob-1", 0).has_value());
  EXPECT_FALSE(auth.session("bob-2", 0).has_value());
  EXPECT_TRUE(auth.session("root-1", 0).has_value()) << "only the revoked user's sessions end";
  EXPECT_EQ(auth.revoke_user(bob), AuthRepository::UserRevocation::already_revoked);
  EXPECT_EQ(auth.revoke_user(bob + 100), AuthRepository::UserRevocation::not_found);

  EXPECT_EQ(auth.revoke_user(carol), AuthRepository::UserRevocation::revoked);
  EXPECT_EQ(auth.revoke_user(root), AuthRepository::UserRevocation::last_admin);
  EXPECT_FALSE(auth.user_by_id(root)->revoked);
  EXPECT_TRUE(auth.session("root-1", 0).has_value()) << "a refused revocation changes nothing";
  EXPECT_EQ(auth.list_users(10).size(), 3u) << "revoked users stay on record";
}

// Two connections (as two server threads or processes) revoking each other's
// admin at once: the check and the update are one transaction, so one wins.
TEST_F(AuthTest, TwoAdminsRevokingEachOtherAtOnceLeaveOneAdmin) {
  const auto a = auth.add_user("a", "h", "admin");
  const auto b = auth.add_user("b", "h", "admin");
  auto other = Database::open(path);
  std::atomic<int> ready{0};
  AuthRepository::UserRevocation ra{}, rb{};
  auto revoke = [&](std::shared_ptr<Database> conn, std::int64_t id, AuthRepository::UserRevocation& out) {
    AuthRepository repo(std::move(conn));
    ++ready;
    while (ready.load() < 2) std::this_thread::yield();
    out = repo.revoke_user(id);
  };
  std::thread t1(revoke, db, b, std::ref(ra));
  std::thread t2(revoke, other, a, std::ref(rb));
  t1.join();
  t2.join();
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM users WHERE role = 'admin' AND revoked = 0"), 1);
  EXPECT_NE(ra, rb);
  EXPECT_TRUE(ra == AuthRepository::UserRevocation::last_admin || rb == AuthRepository::UserRevocation::last_admin);
}

TEST_F(AuthTest, SessionsExpire) {
  const auto user = auth.add_user("alice", "h", "operator");
  const std::int64_t now = 1'700'000'000'000;
  auth.add_session({"sess-hash", user, "csrf-1", now + 60'000});
  auto s = auth.session("sess-hash", now);
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->id_hash, "sess-hash");
  EXPECT_EQ(s->user_id, user);
  EXPECT_EQ(s->csrf_token, "csrf-1");
  EXPECT_EQ(s->expires_at_ms, now + 60'000);
  EXPECT_TRUE(auth.session("sess-hash", now + 59'999).has_value());
  EXPECT_FALSE(auth.session("sess-hash", now + 60'000).has_value()) << "expired at its expiry time";
  EXPECT_FALSE(auth.session("other", now).has_value());
  auth.delete_session("sess-hash");
  EXPECT_FALSE(auth.session("sess-hash", now).has_value());
  auth.delete_session("sess-hash");  // logging out twice is harmless
  EXPECT_THROW(auth.add_session({"x", user + 5, "c", now}), DbError) << "unknown user";
}

TEST_F(AuthTest, AddingASessionDropsExpiredOnes) {
  const auto user = auth.add_user("alice", "h", "operator");
  auth.add_session({"old", user, "c", 1});  // long expired by the system clock
  auth.add_session({"new", user, "c", std::numeric_limits<std::int64_t>::max()});
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM sessions"), 1);
  EXPECT_TRUE(auth.session("new", 0).has_value());
}

TEST_F(AuthTest, ServerSecretIsCreatedOnceAndPersists) {
  const auto s1 = auth.server_secret();
  EXPECT_EQ(s1.size(), 64u);
  EXPECT_EQ(s1.find_first_not_of("0123456789abcdef"), std::string::npos) << s1;
  EXPECT_NE(s1, std::string(64, '0'));
  EXPECT_EQ(auth.server_secret(), s1);
  reopen();
  EXPECT_EQ(AuthRepository(db).server_secret(), s1) << "survives reopen";
  auto other = Database::open(dir.file("other.db"));
  EXPECT_NE(AuthRepository(other).server_secret(), s1) << "random per installation";
}

}  // namespace
}  // namespace navcal::db::test
