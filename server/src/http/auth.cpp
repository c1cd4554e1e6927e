#include "navcal/server/auth.hpp"

#include <sodium.h>
#include <spdlog/spdlog.h>

#include <array>
#include <chrono>
#include <stdexcept>

#include "navcal/db/database.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::server {

namespace {

constexpr std::string_view kTokenPrefix = "nvc_";
constexpr std::size_t kRandomBytes = 32;
// base64url without padding of 32 bytes.
constexpr std::size_t kRandomTextLength = 43;
constexpr std::size_t kFirstAdminPasswordLength = 20;
constexpr std::size_t kMaxTokenNameLength = 200;
constexpr std::string_view kBase64UrlAlphabet =
    "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

void init_sodium() {
  static std::once_flag once;
  static int rc = 0;
  std::call_once(once, [] { rc = sodium_init(); });
  if (rc < 0) throw std::runtime_error("libsodium could not initialise (sodium_init failed); check the installation of libsodium");
}

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// 32 random bytes as 43 base64url characters.
std::string random_text() {
  std::array<unsigned char, kRandomBytes> bytes{};
  randombytes_buf(bytes.data(), bytes.size());
  std::string out(sodium_base64_ENCODED_LEN(kRandomBytes, sodium_base64_VARIANT_URLSAFE_NO_PADDING), '\0');
  sodium_bin2base64(out.data(), out.size(), bytes.data(), bytes.size(), sodium_base64_VARIANT_URLSAFE_NO_PADDING);
  out.resize(kRandomTextLength);
  sodium_memzero(bytes.data(), bytes.size());
  return out;
}

bool is_base64url(std::string_view s) {
  for (char c : s)
    if (kBase64UrlAlphabet.find(c) == std::string_view::npos) return false;
  return true;
}

bool valid_username(const std::string& u) {
  if (u.empty() || u.size() > 64) return false;
  for (char c : u) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

int role_rank(const std::string& role) {
  if (role == "operator") return 1;
  if (role == "reviewer") return 2;
  if (role == "admin") return 3;
  return 0;
}

UserInfo user_info(const db::UserRow& u) {
  return UserInfo{u.id, u.username, u.role, u.created_at_ms, u.revoked, u.revoked_at_ms};
}

TokenInfo token_info(const db::TokenRow& t) {
  return TokenInfo{t.id, t.name, t.role, t.created_at_ms, t.revoked, t.revoked_at_ms};
}

}  // namespace

std::string_view to_string(Principal::Kind k) { return k == Principal::Kind::user ? "user" : "token"; }

std::string credential_id(const Principal& p) { return std::string(to_string(p.kind)) + ":" + std::to_string(p.id); }

Auth::Auth(std::shared_ptr<db::Database> db) : db_(std::move(db)) {
  if (!db_) throw std::invalid_argument("Auth needs an open database");
  init_sodium();
  repo_ = std::make_unique<db::AuthRepository>(db_);
  audit_ = std::make_unique<db::AuditLog>(db_);
}

Auth::~Auth() { sodium_memzero(key_.data(), key_.size()); }

void Auth::validate_role(const std::string& role) {
  if (role_rank(role) == 0)
    throw std::invalid_argument("role must be operator, reviewer or admin, got '" + role + "'");
}

void Auth::validate_username(const std::string& username) {
  if (!valid_username(username))
    throw std::invalid_argument("username must be 1–64 characters of A–Z, a–z, 0–9, '.', '_' or '-', got '" +
                                username + "'");
}

void Auth::validate_password(const std::string& username, const std::string& password) {
  if (password.size() < kMinPasswordLength)
    throw std::invalid_argument("password must have at least " + std::to_string(kMinPasswordLength) +
                                " characters");
  if (password.size() > kMaxPasswordLength)
    throw std::invalid_argument("password must have at most " + std::to_string(kMaxPasswordLength) + " characters");
  if (password == username) throw std::invalid_argument("password must not be the username");
}

bool Auth::role_at_least(const std::string& role, const std::string& required) {
  const int have = role_rank(role), need = role_rank(required);
  return have > 0 && need > 0 && have >= need;
}

std::string Auth::hash_password(const std::string& password) {
  std::string out(crypto_pwhash_STRBYTES, '\0');
  if (crypto_pwhash_str(out.data(), password.data(), password.size(), crypto_pwhash_OPSLIMIT_INTERACTIVE,
                        crypto_pwhash_MEMLIMIT_INTERACTIVE) != 0)
    throw std::runtime_error("hashing the password failed: libsodium could not allocate " +
                             std::to_string(crypto_pwhash_MEMLIMIT_INTERACTIVE / (1024 * 1024)) +
                             " MiB; free memory and retry");
  out.resize(std::char_traits<char>::length(out.c_str()));
  return out;
}

bool Auth::verify_password(const std::string& password, const std::string& hash) {
  if (hash.empty() || hash.size() >= crypto_pwhash_STRBYTES) return false;
  std::array<char, crypto_pwhash_STRBYTES> h{};
  hash.copy(h.data(), hash.size());
  return crypto_pwhash_str_verify(h.data(), password.data(), password.size()) == 0;
}

const std::string& Auth::dummy_hash() {
  std::call_once(dummy_once_, [this] { dummy_hash_ = hash_password(random_text()); });
  return dummy_hash_;
}

std::string Auth::keyed_hash_hex(std::string_view secret_value) {
  if (key_.empty()) {
    const std::string hex = repo_->server_secret();
    std::string key(hex.size() / 2, '\0');
    std::size_t len = 0;
    if (sodium_hex2bin(reinterpret_cast<unsigned char*>(key.data()), key.size(), hex.data(), hex.size(), nullptr,
                       &len, nullptr) != 0 ||
        len < crypto_generichash_KEYBYTES_MIN || len > crypto_generichash_KEYBYTES_MAX)
      throw std::runtime_error("the server secret in the database is not " +
                               std::to_string(crypto_generichash_KEYBYTES_MIN) + "–" +
                               std::to_string(crypto_generichash_KEYBYTES_MAX) +
                               " bytes of hex; restore the database from a backup");
    key.resize(len);
    key_ = std::move(key);
  }
  std::array<unsigned char, crypto_generichash_BYTES> digest{};
  crypto_generichash(digest.data(), digest.size(), reinterpret_cast<const unsigned char*>(secret_value.data()),
                     secret_value.size(), reinterpret_cast<const unsigned char*>(key_.data()), key_.size());
  std::string hex(digest.size() * 2 + 1, '\0');
  sodium_bin2hex(hex.data(), hex.size(), digest.data(), digest.size());
  hex.pop_back();
  return hex;
}

std::int64_t Auth::create_user(const std::string& username, const std::string& password, const std::string& role,
                               const std::string& actor) {
  validate_username(username);
  validate_password(username, password);
  validate_role(role);
  const std::string hash = hash_password(password);
  std::lock_guard lk(lk_);
  if (repo_->user_by_name(username))
    throw std::invalid_argument("user '" + username + "' already exists; choose another name");
  const std::int64_t id = repo_->add_user(username, hash, role);
  record(actor, "user.create", username + " (user " + std::to_string(id) + ") role=" + role);
  return id;
}

std::vector<UserInfo> Auth::list_users(int limit, std::int64_t before_id) {
  std::lock_guard lk(lk_);
  std::vector<UserInfo> out;
  for (const auto& u : repo_->list_users(limit, before_id)) out.push_back(user_info(u));
  return out;
}

std::optional<UserInfo> Auth::user(std::int64_t id) {
  std::lock_guard lk(lk_);
  if (auto u = repo_->user_by_id(id)) return user_info(*u);
  return std::nullopt;
}

Revocation Auth::revoke_user(std::int64_t id, const Principal& by) {
  if (by.kind == Principal::Kind::user && by.id == id) return Revocation::self;
  std::lock_guard lk(lk_);
  const auto user = repo_->user_by_id(id);
  switch (repo_->revoke_user(id)) {
    case db::AuthRepository::UserRevocation::not_found: return Revocation::not_found;
    case db::AuthRepository::UserRevocation::already_revoked: return Revocation::already_revoked;
    case db::AuthRepository::UserRevocation::last_admin: return Revocation::last_admin;
    case db::AuthRepository::UserRevocation::revoked: break;
  }
  record(by.name, "user.revoke",
         (user ? user->username : std::string("?")) + " (user " + std::to_string(id) + "): sessions ended");
  return Revocation::revoked;
}

std::string Auth::create_token(const std::string& name, const std::string& role) {
  return issue_token(name, role, "system").token;
}

IssuedToken Auth::issue_token(const std::string& name, const std::string& role, const std::string& actor) {
  if (name.empty()) throw std::invalid_argument("a token needs a name (who or what uses it, e.g. \"lims\")");
  if (name.size() > kMaxTokenNameLength)
    throw std::invalid_argument("a token's name must have at most " + std::to_string(kMaxTokenNameLength) +
                                " characters");
  validate_role(role);
  IssuedToken issued;
  issued.token = std::string(kTokenPrefix) + random_text();
  std::lock_guard lk(lk_);
  const std::int64_t id = repo_->add_token(name, role, keyed_hash_hex(issued.token));
  record(actor, "token.create", name + " (token " + std::to_string(id) + ") role=" + role);
  issued.info = token_info(*repo_->token_by_id(id));
  return issued;
}

std::vector<TokenInfo> Auth::list_tokens(int limit, std::int64_t before_id) {
  std::lock_guard lk(lk_);
  std::vector<TokenInfo> out;
  for (const auto& t : repo_->list_tokens(limit, before_id)) out.push_back(token_info(t));
  return out;
}

std::optional<TokenInfo> Auth::token(std::int64_t id) {
  std::lock_guard lk(lk_);
  if (auto t = repo_->token_by_id(id)) return token_info(*t);
  return std::nullopt;
}

Revocation Auth::revoke_token(std::int64_t id, const std::string& actor) {
  std::lock_guard lk(lk_);
  const auto t = repo_->token_by_id(id);
  if (!t) return Revocation::not_found;
  if (t->revoked) return Revocation::already_revoked;
  repo_->revoke_token(id);
  record(actor, "token.revoke", t->name + " (token " + std::to_string(id) + ")");
  return Revocation::revoked;
}

std::optional<Principal> Auth::authenticate_bearer(const std::string& token) {
  if (token.size() != kTokenPrefix.size() + kRandomTextLength || !token.starts_with(kTokenPrefix) ||
      !is_base64url(std::string_view(token).substr(kTokenPrefix.size())))
    return std::nullopt;
  std::lock_guard lk(lk_);
  const auto row = repo_->token_by_hash(keyed_hash_hex(token));
  if (!row || row->revoked) return std::nullopt;
  return Principal{Principal::Kind::token, row->name, row->role, "", row->id};
}

std::optional<LoginResult> Auth::login(const std::string& username, const std::string& password) {
  std::optional<db::UserRow> user;
  {
    std::lock_guard lk(lk_);
    user = repo_->user_by_name(username);
  }
  // Verify against a dummy hash for an unknown user, so both failures cost the same.
  const bool password_ok = verify_password(password, user ? user->password_hash : dummy_hash());
  std::lock_guard lk(lk_);
  if (!password_ok || !user || user->revoked) {
    audit_->append(username, "login.failed",
                   !user ? "unknown user" : (!password_ok ? "wrong password" : "revoked user"));
    return std::nullopt;
  }
  LoginResult r;
  r.session_cookie = random_text();
  r.principal = Principal{Principal::Kind::user, user->username, user->role, random_text(), user->id};
  repo_->add_session(db::SessionRow{keyed_hash_hex(r.session_cookie), user->id, r.principal.csrf_token,
                                    now_ms() + kSessionLifetimeS * 1000});
  audit_->append(user->username, "login", "session opened");
  return r;
}

std::optional<Principal> Auth::authenticate_session(const std::string& session_cookie) {
  if (session_cookie.size() != kRandomTextLength || !is_base64url(session_cookie)) return std::nullopt;
  std::lock_guard lk(lk_);
  const auto s = repo_->session(keyed_hash_hex(session_cookie), now_ms());
  if (!s) return std::nullopt;
  const auto user = repo_->user_by_id(s->user_id);
  if (!user || user->revoked) return std::nullopt;
  return Principal{Principal::Kind::user, user->username, user->role, s->csrf_token, user->id};
}

void Auth::logout(const std::string& session_cookie) {
  if (session_cookie.size() != kRandomTextLength || !is_base64url(session_cookie)) return;
  std::lock_guard lk(lk_);
  const std::string h = keyed_hash_hex(session_cookie);
  if (const auto s = repo_->session(h, now_ms())) {
    const auto user = repo_->user_by_id(s->user_id);
    repo_->delete_session(h);
    audit_->append(user ? user->username : std::string("unknown"), "logout", "session closed");
  }
}

std::string Auth::random_password(std::size_t length) {
  init_sodium();
  std::string password;
  password.reserve(length);
  for (std::size_t i = 0; i < length; ++i)
    password += kBase64UrlAlphabet[randombytes_uniform(static_cast<std::uint32_t>(kBase64UrlAlphabet.size()))];
  return password;
}

std::optional<std::string> Auth::ensure_first_admin() {
  const std::string password = random_password(kFirstAdminPasswordLength);
  {
    std::lock_guard lk(lk_);
    if (repo_->count_users() > 0) return std::nullopt;
  }
  const std::string hash = hash_password(password);
  std::lock_guard lk(lk_);
  if (repo_->count_users() > 0) return std::nullopt;  // someone else was first
  repo_->add_user("admin", hash, "admin");
  audit_->append("system", "user.create", "admin role=admin (first start)");
  return password;
}

void Auth::audit(const std::string& actor, const std::string& action, const std::string& detail) {
  std::lock_guard lk(lk_);
  audit_->append(actor, action, detail);
}

void Auth::record(const std::string& actor, const std::string& action, const std::string& detail) noexcept {
  try {
    audit_->append(actor, action, detail);
  } catch (const std::exception& e) {
    spdlog::error("audit log: could not record {} by {} ({}): {}", action, actor, detail, e.what());
  }
}

}  // namespace navcal::server
