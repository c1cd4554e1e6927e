// Users, tokens, sessions and the server secret.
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
