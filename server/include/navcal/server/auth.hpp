#pragma once
// Users, passwords, browser sessions and bearer tokens (libsodium), used by the
// HTTP routes and by the `navcal user` CLI. Thread-safe: every database access is
// serialised inside; password hashing runs outside the lock.
//
// - Passwords: crypto_pwhash_str (Argon2id, "interactive" limits); verification is
//   crypto_pwhash_str_verify, and an unknown user is checked against a dummy hash
//   so both failures take the same time and give the same answer.
// - Bearer tokens: "nvc_" + 43 base64url characters (32 random bytes). Only the hex
//   of BLAKE2b-256 keyed with AuthRepository::server_secret() is stored.
// - Sessions: a random cookie value (stored by the same keyed hash) and a CSRF token,
//   valid for kSessionLifetimeS.
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace navcal::db {
class Database;
class AuthRepository;
class AuditLog;
}  // namespace navcal::db

namespace navcal::server {

/// Who is making a request.
struct Principal {
  enum class Kind { user, token };
  Kind kind = Kind::user;
  std::string name;        ///< username, or the token's name
  std::string role;        ///< operator, reviewer, admin
  std::string csrf_token;  ///< the session's CSRF token ("" for bearer tokens)
  std::int64_t id = 0;     ///< the user's or the token's id (names of tokens need not be unique)
};

std::string_view to_string(Principal::Kind k);
/// "user:<id>" or "token:<id>": one credential, whatever its name.
std::string credential_id(const Principal& p);

/// A user as the administration lists them (never the password hash).
struct UserInfo {
  std::int64_t id = 0;
  std::string username;
  std::string role;
  std::int64_t created_at_ms = 0;  ///< Unix ms
  bool revoked = false;
  std::int64_t revoked_at_ms = 0;  ///< 0 while not revoked
};

/// A bearer token as the administration lists them (never the token or its hash).
struct TokenInfo {
  std::int64_t id = 0;
  std::string name;
  std::string role;
  std::int64_t created_at_ms = 0;
  bool revoked = false;
  std::int64_t revoked_at_ms = 0;  ///< 0 while not revoked, or revoked before revocation times were kept
};

/// A new bearer token: its record and its plaintext (shown once, never stored).
struct IssuedToken {
  TokenInfo info;
  std::string token;
};

enum class Revocation {
  revoked,          ///< done: refused from now on
  not_found,
  already_revoked,
  last_admin,       ///< the last admin who is not revoked stays
  self,             ///< a user cannot revoke themselves
};

/// A successful login: who, and the cookie value to set (plaintext, shown once).
struct LoginResult {
  Principal principal;
  std::string session_cookie;
};

class Auth {
 public:
  static constexpr std::int64_t kSessionLifetimeS = 43'200;  ///< 12 h, the cookie's Max-Age
  static constexpr std::size_t kMinPasswordLength = 12;
  static constexpr std::size_t kMaxPasswordLength = 1024;

  /// Calls sodium_init() (once per process); throws std::runtime_error when libsodium
  /// cannot initialise.
  explicit Auth(std::shared_ptr<db::Database> db);
  ~Auth();
  Auth(const Auth&) = delete;
  Auth& operator=(const Auth&) = delete;

  /// Throws std::invalid_argument unless role is operator, reviewer or admin.
  static void validate_role(const std::string& role);
  /// Throws std::invalid_argument unless the username is 1–64 of [A-Za-z0-9._-].
  static void validate_username(const std::string& username);
  /// Throws std::invalid_argument unless the password has kMinPasswordLength…
  /// kMaxPasswordLength characters and is not the username.
  static void validate_password(const std::string& username, const std::string& password);
  /// admin ⊇ reviewer ⊇ operator. Unknown roles have no rights.
  static bool role_at_least(const std::string& role, const std::string& required);

  /// `length` characters of the base64url alphabet from randombytes_uniform (a new
  /// user's initial password).
  static std::string random_password(std::size_t length = 20);

  /// crypto_pwhash_str. Throws std::runtime_error when the hash cannot be computed
  /// (out of memory).
  std::string hash_password(const std::string& password);
  /// Constant-time check of `password` against a crypto_pwhash_str hash.
  bool verify_password(const std::string& password, const std::string& hash);

  /// Adds a user (audited as done by `actor`). Throws std::invalid_argument for an
  /// invalid username (1–64 of [A-Za-z0-9._-]), a password outside
  /// kMinPasswordLength…kMaxPasswordLength characters or equal to the username, a
  /// bad role, or an existing username.
  std::int64_t create_user(const std::string& username, const std::string& password, const std::string& role,
                           const std::string& actor = "system");
  /// Users, newest first, up to `limit`, below id `before_id` when it is > 0.
  std::vector<UserInfo> list_users(int limit, std::int64_t before_id = 0);
  std::optional<UserInfo> user(std::int64_t id);
  /// Revokes the user `id` on behalf of `by`: they can no longer log in and their
  /// sessions end at once. Refuses `by` themselves and the last admin. Audited when done.
  Revocation revoke_user(std::int64_t id, const Principal& by);

  /// Creates a bearer token; returns its plaintext (shown once), stores its hash.
  /// Throws std::invalid_argument for an empty name or a bad role.
  std::string create_token(const std::string& name, const std::string& role);
  /// As create_token, audited as done by `actor`, with the token's record.
  /// Throws std::invalid_argument for a name that is empty or over 200 characters, or a bad role.
  IssuedToken issue_token(const std::string& name, const std::string& role, const std::string& actor);
  /// Tokens, newest first, up to `limit`, below id `before_id` when it is > 0.
  std::vector<TokenInfo> list_tokens(int limit, std::int64_t before_id = 0);
  std::optional<TokenInfo> token(std::int64_t id);
  /// Revokes the token `id`: it is refused from the next request on. Audited when done.
  Revocation revoke_token(std::int64_t id, const std::string& actor);
  /// The token's principal, or nullopt for a malformed, unknown or revoked token.
  std::optional<Principal> authenticate_bearer(const std::string& token);

  /// Checks the password and opens a session; nullopt for an unknown user or a wrong
  /// password alike (both audited as a failed login).
  std::optional<LoginResult> login(const std::string& username, const std::string& password);
  /// The session's user, or nullopt when the cookie value is unknown or expired.
  std::optional<Principal> authenticate_session(const std::string& session_cookie);
  /// Ends the session (a no-op when it does not exist).
  void logout(const std::string& session_cookie);

  /// When there are no users yet: creates "admin" (role admin) with a random
  /// 20-character password (base64url alphabet, from randombytes) and returns the
  /// password; otherwise nullopt.
  std::optional<std::string> ensure_first_admin();

  /// Appends to the hash-chained audit log (thread-safe).
  void audit(const std::string& actor, const std::string& action, const std::string& detail);

  /// The database the credentials live in (for the services beside Auth that
  /// the routes use: webhooks, Idempotency-Key replays).
  const std::shared_ptr<db::Database>& database() const { return db_; }

 private:
  /// Audits an action that has already happened: a failed write is logged, not
  /// thrown (the caller would retry an action that is done). Needs lk_ held.
  void record(const std::string& actor, const std::string& action, const std::string& detail) noexcept;

  std::string keyed_hash_hex(std::string_view secret_value);  // needs lk_ held
  const std::string& dummy_hash();

  std::shared_ptr<db::Database> db_;
  std::unique_ptr<db::AuthRepository> repo_;
  std::unique_ptr<db::AuditLog> audit_;
  std::mutex lk_;
  std::string key_;         // the server secret, as key bytes (loaded on first use)
  std::once_flag dummy_once_;
  std::string dummy_hash_;  // compared against when the user does not exist
};

}  // namespace navcal::server
