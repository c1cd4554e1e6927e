// Auth: passwords, users, bearer tokens, browser sessions and the first admin, over
// a real SQLite file (the database is inspected to see what is and is not stored).
#include <gtest/gtest.h>
#include <sodium.h>

#include <array>
#include <atomic>
#include <chrono>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "http_test_bench.hpp"
#include "navcal/db/database.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/auth.hpp"

using namespace navcal;
using server::Auth;
using server::Principal;

namespace {

struct AuthDb {
  AuthDb() : dir("authtest") {
    db = db::Database::open((dir.path / "navcal.db").string());
    auth = std::make_unique<Auth>(db);
  }
  httptest::TempDir dir;
  std::shared_ptr<db::Database> db;
  std::unique_ptr<Auth> auth;

  std::int64_t count(const std::string& sql) {
    auto st = db->prepare(sql);
    EXPECT_TRUE(st.step()) << sql;
    return st.col_int(0);
  }
  /// Every text value of every row of `table`, joined (to look for a secret in it).
  std::string all_text(const std::string& table) {
    auto st = db->prepare("SELECT * FROM " + table);
    std::string out;
    while (st.step())
      for (int i = 0; i < 8; ++i) {
        try {
          out += st.col_text(i);
          out += '\n';
        } catch (const std::exception&) {
          break;  // past the last column
        }
      }
    return out;
  }
  /// The raw bytes of the database file and its WAL.
  std::string file_bytes() {
    std::string out;
    for (const char* suffix : {"", "-wal"}) {
      std::ifstream in(dir.path / (std::string("navcal.db") + suffix), std::ios::binary);
      std::ostringstream ss;
      ss << in.rdbuf();
      out += ss.str();
    }
    return out;
  }
  /// Hex of BLAKE2b-256 of `value` keyed with the server secret stored in the database.
  std::string keyed_hash(const std::string& value) {
    const std::string hex = db::AuthRepository(db).server_secret();  // created on first use
    std::vector<unsigned char> key(hex.size() / 2);
    std::size_t len = 0;
    EXPECT_EQ(sodium_hex2bin(key.data(), key.size(), hex.data(), hex.size(), nullptr, &len, nullptr), 0);
    key.resize(len);
    return blake2b_hex(value, key.data(), key.size());
  }
  static std::string blake2b_hex(const std::string& value, const unsigned char* key, std::size_t key_len) {
    std::array<unsigned char, crypto_generichash_BYTES> d{};
    crypto_generichash(d.data(), d.size(), reinterpret_cast<const unsigned char*>(value.data()), value.size(), key,
                       key_len);
    std::string out(d.size() * 2 + 1, '\0');
    sodium_bin2hex(out.data(), out.size(), d.data(), d.size());
    out.pop_back();
    return out;
  }
};

const std::regex kTokenFormat("^nvc_[A-Za-z0-9_-]{43}$");
const std::regex kBase64Url43("^[A-Za-z0-9_-]{43}$");
const std::regex kHex64("^[0-9a-f]{64}$");

void expect_invalid_user(Auth& auth, const std::string& name, const std::string& password, const std::string& role,
                         const std::string& message_part) {
  try {
    auth.create_user(name, password, role);
    ADD_FAILURE() << "accepted user '" << name << "' role '" << role << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(message_part), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(AuthPassword, HashIsArgon2idSaltedAndVerifies) {
  AuthDb t;
  ASSERT_EQ(sodium_init() < 0, false);
  const std::string h1 = t.auth->hash_password("correct horse");
  const std::string h2 = t.auth->hash_password("correct horse");
  EXPECT_TRUE(h1.starts_with("$argon2id$")) << h1;
  EXPECT_EQ(h1.find("correct horse"), std::string::npos);
  EXPECT_NE(h1, h2) << "each hash has its own salt";
  EXPECT_TRUE(t.auth->verify_password("correct horse", h1));
  EXPECT_TRUE(t.auth->verify_password("correct horse", h2));
  EXPECT_FALSE(t.auth->verify_password("correct horsE", h1));
  EXPECT_FALSE(t.auth->verify_password("", h1));
  EXPECT_FALSE(t.auth->verify_password("correct horse", ""));
  EXPECT_FALSE(t.auth->verify_password("correct horse", "not a hash"));
  EXPECT_FALSE(t.auth->verify_password("correct horse", h1 + std::string(200, 'x')));
  // A tampered hash (one character of the digest changed) no longer verifies.
  std::string tampered = h1;
  tampered.back() = tampered.back() == 'A' ? 'B' : 'A';
  EXPECT_FALSE(t.auth->verify_password("correct horse", tampered));
}

TEST(AuthUsers, CreateUserValidation) {
  AuthDb t;
  expect_invalid_user(*t.auth, "", "password-one", "operator", "username");
  expect_invalid_user(*t.auth, std::string(65, 'a'), "password-one", "operator", "username");
  expect_invalid_user(*t.auth, "with space", "password-one", "operator", "username");
  expect_invalid_user(*t.auth, "semi;colon", "password-one", "operator", "username");
  expect_invalid_user(*t.auth, "\xc3\xbc" "ser", "password-one", "operator", "username");
  expect_invalid_user(*t.auth, "alice", "elevenchars", "operator", "at least 12");
  expect_invalid_user(*t.auth, "alice", std::string(1025, 'p'), "operator", "at most 1024");
  expect_invalid_user(*t.auth, "alice-in-lab", "alice-in-lab", "operator", "not be the username");
  expect_invalid_user(*t.auth, "alice", "password-one", "root", "role");
  expect_invalid_user(*t.auth, "alice", "password-one", "", "role");
  EXPECT_EQ(t.count("SELECT count(*) FROM users"), 0);

  const auto id = t.auth->create_user(std::string(64, 'a'), "exactly12chr", "reviewer");
  EXPECT_GT(id, 0);
  EXPECT_GT(t.auth->create_user("Op.er_at-or9", "password-one", "operator"), id);
  expect_invalid_user(*t.auth, "Op.er_at-or9", "another-password", "admin", "already exists");
  EXPECT_EQ(t.count("SELECT count(*) FROM users"), 2);
  // The password itself is not stored, only its Argon2id hash.
  EXPECT_EQ(t.all_text("users").find("password-one"), std::string::npos);
  EXPECT_EQ(t.count("SELECT count(*) FROM users WHERE password_hash LIKE '$argon2id$%'"), 2);
}

TEST(AuthUsers, Roles) {
  EXPECT_NO_THROW(Auth::validate_role("operator"));
  EXPECT_NO_THROW(Auth::validate_role("reviewer"));
  EXPECT_NO_THROW(Auth::validate_role("admin"));
  EXPECT_THROW(Auth::validate_role("Admin"), std::invalid_argument);
  EXPECT_THROW(Auth::validate_role("superuser"), std::invalid_argument);
  EXPECT_TRUE(Auth::role_at_least("admin", "operator"));
  EXPECT_TRUE(Auth::role_at_least("admin", "reviewer"));
  EXPECT_TRUE(Auth::role_at_least("reviewer", "operator"));
  EXPECT_TRUE(Auth::role_at_least("operator", "operator"));
  EXPECT_FALSE(Auth::role_at_least("operator", "reviewer"));
  EXPECT_FALSE(Auth::role_at_least("reviewer", "admin"));
  EXPECT_FALSE(Auth::role_at_least("guest", "operator"));
  EXPECT_FALSE(Auth::role_at_least("admin", "guest"));
  EXPECT_FALSE(Auth::role_at_least("", ""));
}

TEST(AuthTokens, FormatAndPrincipal) {
  AuthDb t;
  const std::string a = t.auth->create_token("lims", "operator");
  const std::string b = t.auth->create_token("lims", "operator");
  EXPECT_TRUE(std::regex_match(a, kTokenFormat)) << a;
  EXPECT_TRUE(std::regex_match(b, kTokenFormat)) << b;
  EXPECT_NE(a, b);
  const auto p = t.auth->authenticate_bearer(a);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->kind, Principal::Kind::token);
  EXPECT_EQ(p->name, "lims");
  EXPECT_EQ(p->role, "operator");
  EXPECT_EQ(p->csrf_token, "");
  EXPECT_EQ(server::to_string(p->kind), "token");
  const std::string c = t.auth->create_token("report-robot", "reviewer");
  ASSERT_TRUE(t.auth->authenticate_bearer(c).has_value());
  EXPECT_EQ(t.auth->authenticate_bearer(c)->role, "reviewer");
  EXPECT_EQ(t.auth->authenticate_bearer(c)->name, "report-robot");

  EXPECT_THROW(t.auth->create_token("", "operator"), std::invalid_argument);
  EXPECT_THROW(t.auth->create_token("x", "root"), std::invalid_argument);
}

// Guards "stored hashed": the tokens table holds only the keyed BLAKE2b-256 hex; the
// plaintext is nowhere in the database, neither in a row nor in the file's bytes.
TEST(AuthTokens, OnlyKeyedHashIsStored) {
  AuthDb t;
  const std::string token = t.auth->create_token("lims", "admin");
  ASSERT_EQ(t.count("SELECT count(*) FROM tokens"), 1);
  std::string stored;
  {
    auto st = t.db->prepare("SELECT token_hash FROM tokens");
    ASSERT_TRUE(st.step());
    stored = st.col_text(0);
  }
  EXPECT_TRUE(std::regex_match(stored, kHex64)) << stored;
  EXPECT_EQ(stored, t.keyed_hash(token)) << "BLAKE2b-256 keyed with the server secret";
  EXPECT_NE(stored, AuthDb::blake2b_hex(token, nullptr, 0)) << "an unkeyed hash would be guessable offline";
  const std::string random_part = token.substr(4);
  for (const char* table : {"tokens", "settings", "audit_log", "users", "sessions"})
    EXPECT_EQ(t.all_text(table).find(random_part), std::string::npos) << table;
  EXPECT_EQ(t.file_bytes().find(random_part), std::string::npos);
}

TEST(AuthTokens, RevokedUnknownAndMalformedRefused) {
  AuthDb t;
  const std::string token = t.auth->create_token("lims", "operator");
  const std::string keep = t.auth->create_token("other", "operator");
  ASSERT_TRUE(t.auth->authenticate_bearer(token));

  std::int64_t id = 0;
  {
    auto st = t.db->prepare("SELECT id FROM tokens WHERE name = 'lims'");
    ASSERT_TRUE(st.step());
    id = st.col_int(0);
  }
  db::AuthRepository(t.db).revoke_token(id);
  EXPECT_FALSE(t.auth->authenticate_bearer(token)) << "revoked";
  EXPECT_TRUE(t.auth->authenticate_bearer(keep)) << "revoking one token leaves the others";

  // Well-formed but never issued.
  std::string unknown = keep;
  unknown[10] = unknown[10] == 'A' ? 'B' : 'A';
  EXPECT_FALSE(t.auth->authenticate_bearer(unknown));
  EXPECT_FALSE(t.auth->authenticate_bearer("nvc_" + std::string(43, 'A')));

  const std::string body = keep.substr(4);
  for (const std::string& bad :
       {std::string(), std::string("nvc_"), "xyz_" + body, "NVC_" + body, body, "nvc_" + body.substr(1),
        keep + "A", keep + "\n", " " + keep, "nvc_" + body.substr(0, 42) + "=", "nvc_" + body.substr(0, 42) + "+",
        "nvc_" + body.substr(0, 42) + "/", std::string("nvc_' OR '1'='1' --") + std::string(24, 'a'),
        keep.substr(0, 20) + std::string(1, '\0') + keep.substr(21)}) {
    EXPECT_FALSE(t.auth->authenticate_bearer(bad)) << "accepted '" << bad << "'";
  }
}

TEST(AuthSessions, LoginSessionLogout) {
  AuthDb t;
  t.auth->create_user("alice", "alice-password", "reviewer");
  const auto failures_before = t.count("SELECT count(*) FROM audit_log WHERE action = 'login.failed'");
  EXPECT_FALSE(t.auth->login("alice", "wrong-password"));
  EXPECT_FALSE(t.auth->login("mallory", "alice-password"));
  EXPECT_FALSE(t.auth->login("alice", ""));
  EXPECT_EQ(t.count("SELECT count(*) FROM audit_log WHERE action = 'login.failed'"), failures_before + 3);

  const auto r = t.auth->login("alice", "alice-password");
  ASSERT_TRUE(r.has_value());
  EXPECT_TRUE(std::regex_match(r->session_cookie, kBase64Url43)) << r->session_cookie;
  EXPECT_TRUE(std::regex_match(r->principal.csrf_token, kBase64Url43)) << r->principal.csrf_token;
  EXPECT_NE(r->session_cookie, r->principal.csrf_token);
  EXPECT_EQ(r->principal.kind, Principal::Kind::user);
  EXPECT_EQ(r->principal.name, "alice");
  EXPECT_EQ(r->principal.role, "reviewer");

  // The cookie value is stored only as its keyed hash.
  EXPECT_EQ(t.all_text("sessions").find(r->session_cookie), std::string::npos);
  EXPECT_EQ(t.count("SELECT count(*) FROM sessions WHERE id_hash = '" + t.keyed_hash(r->session_cookie) + "'"), 1);

  const auto s = t.auth->authenticate_session(r->session_cookie);
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->name, "alice");
  EXPECT_EQ(s->role, "reviewer");
  EXPECT_EQ(s->kind, Principal::Kind::user);
  EXPECT_EQ(s->csrf_token, r->principal.csrf_token);

  // A second session is independent of the first.
  const auto r2 = t.auth->login("alice", "alice-password");
  ASSERT_TRUE(r2.has_value());
  EXPECT_NE(r2->session_cookie, r->session_cookie);
  EXPECT_NE(r2->principal.csrf_token, r->principal.csrf_token);

  EXPECT_FALSE(t.auth->authenticate_session(""));
  EXPECT_FALSE(t.auth->authenticate_session(r->session_cookie.substr(1)));
  EXPECT_FALSE(t.auth->authenticate_session(r->session_cookie + "x"));
  EXPECT_FALSE(t.auth->authenticate_session(std::string(43, 'A')));
  EXPECT_FALSE(t.auth->authenticate_bearer("nvc_" + r->session_cookie)) << "a cookie is no bearer token";

  t.auth->logout(r->session_cookie);
  EXPECT_FALSE(t.auth->authenticate_session(r->session_cookie));
  EXPECT_TRUE(t.auth->authenticate_session(r2->session_cookie));
  EXPECT_NO_THROW(t.auth->logout(r->session_cookie));   // already closed
  EXPECT_NO_THROW(t.auth->logout("not a cookie value"));
  EXPECT_NO_THROW(t.auth->logout(std::string(43, 'Z')));
  EXPECT_TRUE(t.auth->authenticate_session(r2->session_cookie));
  EXPECT_TRUE(db::AuditLog(t.db).verify());
}

// Guards the expiry check: a session row past its expiry no longer authenticates.
TEST(AuthSessions, ExpiredSessionRefused) {
  AuthDb t;
  const auto uid = t.auth->create_user("bob", "bob-password", "operator");
  const auto now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
  const std::string live = std::string(42, 'L') + "A", dead = std::string(42, 'D') + "A";
  db::AuthRepository repo(t.db);
  repo.add_session({t.keyed_hash(dead), uid, "csrf-dead", now_ms - 1000});
  repo.add_session({t.keyed_hash(live), uid, "csrf-live", now_ms + 60'000});
  EXPECT_FALSE(t.auth->authenticate_session(dead));
  const auto p = t.auth->authenticate_session(live);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->name, "bob");
  EXPECT_EQ(p->csrf_token, "csrf-live");
}

TEST(AuthFirstAdmin, CreatedOnceWithRandomPassword) {
  AuthDb t;
  const auto pw = t.auth->ensure_first_admin();
  ASSERT_TRUE(pw.has_value());
  EXPECT_TRUE(std::regex_match(*pw, std::regex("^[A-Za-z0-9_-]{20}$"))) << *pw;
  EXPECT_FALSE(t.auth->ensure_first_admin()) << "only the first start creates it";
  EXPECT_EQ(t.count("SELECT count(*) FROM users"), 1);
  EXPECT_EQ(t.count("SELECT count(*) FROM users WHERE username = 'admin' AND role = 'admin'"), 1);
  const auto r = t.auth->login("admin", *pw);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->principal.role, "admin");
  EXPECT_EQ(t.all_text("users").find(*pw), std::string::npos);

  // A second database: another random password.
  AuthDb u;
  const auto pw2 = u.auth->ensure_first_admin();
  ASSERT_TRUE(pw2.has_value());
  EXPECT_NE(*pw, *pw2);
}

TEST(AuthFirstAdmin, NotCreatedWhenUsersExist) {
  AuthDb t;
  t.auth->create_user("carol", "carol-password", "operator");
  EXPECT_FALSE(t.auth->ensure_first_admin());
  EXPECT_EQ(t.count("SELECT count(*) FROM users WHERE username = 'admin'"), 0);
}

// Guards the race at first start: two callers at once create one admin between them.
TEST(AuthFirstAdmin, ConcurrentCallersCreateOneAdmin) {
  AuthDb t;
  std::atomic<int> created{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 2; ++i)
    threads.emplace_back([&] {
      if (t.auth->ensure_first_admin()) ++created;
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(created.load(), 1);
  EXPECT_EQ(t.count("SELECT count(*) FROM users"), 1);
}
