// AuthRepository: users, bearer tokens (hashed), browser sessions, server secret.
#include <sodium.h>
#include <sqlite3.h>

#include <array>

#include "detail.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db {
namespace {

bool is_role(const std::string& r) { return r == "operator" || r == "reviewer" || r == "admin"; }

constexpr std::string_view kUserColumns = "id, username, password_hash, role, created_at_ms, revoked, revoked_at_ms";
constexpr std::string_view kTokenColumns = "id, name, role, token_hash, created_at_ms, revoked, revoked_at_ms";

UserRow read_user(const Statement& st) {
  return UserRow{st.col_int(0), st.col_text(1), st.col_text(2), st.col_text(3),
                 st.col_int(4), st.col_int(5) != 0, st.col_int(6)};
}

TokenRow read_token(const Statement& st) {
  return TokenRow{st.col_int(0), st.col_text(1), st.col_text(2), st.col_text(3),
                  st.col_int(4), st.col_int(5) != 0, st.col_int(6)};
}

constexpr std::string_view kServerSecretKey = "server_secret";

}  // namespace

// ---- users ----------------------------------------------------------------------

std::int64_t AuthRepository::add_user(const std::string& username, const std::string& password_hash,
                                      const std::string& role) {
  if (username.empty()) throw DbError("cannot add a user without a username");
  if (!is_role(role)) throw DbError("cannot add user '" + username + "': role '" + role + "' is not operator, reviewer or admin");
  try {
    return detail::with_purpose("adding user '" + username + "'", [&] {
      auto st = db_->prepare("INSERT INTO users (username, password_hash, role, created_at_ms) VALUES (?, ?, ?, ?)");
      st.bind(1, username).bind(2, password_hash).bind(3, role).bind(4, detail::now_ms()).run();
      return db_->last_insert_id();
    });
  } catch (const DbError& e) {
    if (e.code() == SQLITE_CONSTRAINT_UNIQUE) throw DbError("user '" + username + "' exists", e.code());
    throw;
  }
}

std::optional<UserRow> AuthRepository::user_by_name(const std::string& username) const {
  return detail::with_purpose("looking up user '" + username + "'", [&]() -> std::optional<UserRow> {
    auto st = db_->prepare(detail::select_from(kUserColumns, "users", "WHERE username = ?"));
    st.bind(1, username);
    if (!st.step()) return std::nullopt;
    return read_user(st);
  });
}

std::optional<UserRow> AuthRepository::user_by_id(std::int64_t id) const {
  return detail::with_purpose("looking up user " + std::to_string(id), [&]() -> std::optional<UserRow> {
    auto st = db_->prepare(detail::select_from(kUserColumns, "users", "WHERE id = ?"));
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    return read_user(st);
  });
}

std::int64_t AuthRepository::count_users() const {
  return detail::with_purpose("counting users", [&] {
    auto st = db_->prepare("SELECT COUNT(*) FROM users");
    st.step();
    return st.col_int(0);
  });
}

std::vector<UserRow> AuthRepository::list_users(int limit, std::int64_t before_id) const {
  return detail::with_purpose("listing users", [&] {
    return detail::newest_first(*db_, kUserColumns, "users", limit, before_id, read_user);
  });
}

AuthRepository::UserRevocation AuthRepository::revoke_user(std::int64_t id) {
  return detail::with_purpose("revoking user " + std::to_string(id), [&] {
    // One write transaction: two admins revoking each other at once cannot
    // both pass the last-admin check.
    Database::Transaction tx(*db_);
    const auto user = user_by_id(id);
    if (!user) return UserRevocation::not_found;
    if (user->revoked) return UserRevocation::already_revoked;
    if (user->role == "admin") {
      auto st = db_->prepare("SELECT COUNT(*) FROM users WHERE role = 'admin' AND revoked = 0 AND id <> ?");
      st.bind(1, id);
      st.step();
      if (st.col_int(0) == 0) return UserRevocation::last_admin;
    }
    auto upd = db_->prepare("UPDATE users SET revoked = 1, revoked_at_ms = ? WHERE id = ?");
    upd.bind(1, detail::now_ms()).bind(2, id).run();
    auto end_sessions = db_->prepare("DELETE FROM sessions WHERE user_id = ?");
    end_sessions.bind(1, id).run();
    tx.commit();
    return UserRevocation::revoked;
  });
}

// ---- tokens -------------------------------------------------------------------------

std::int64_t AuthRepository::add_token(const std::string& name, const std::string& role,
                                       const std::string& token_hash) {
  if (role.empty()) throw DbError("cannot add token '" + name + "' without a role");
  if (token_hash.empty()) throw DbError("cannot add token '" + name + "' without its hash");
  try {
    return detail::with_purpose("adding token '" + name + "'", [&] {
      auto st = db_->prepare("INSERT INTO tokens (name, role, token_hash, created_at_ms) VALUES (?, ?, ?, ?)");
      st.bind(1, name).bind(2, role).bind(3, token_hash).bind(4, detail::now_ms()).run();
      return db_->last_insert_id();
    });
  } catch (const DbError& e) {
    if (e.code() == SQLITE_CONSTRAINT_UNIQUE) {
      throw DbError("cannot add token '" + name + "': a token with the same hash exists", e.code());
    }
    throw;
  }
}

std::optional<TokenRow> AuthRepository::token_by_hash(const std::string& token_hash) const {
  return detail::with_purpose("looking up a token", [&]() -> std::optional<TokenRow> {
    auto st = db_->prepare(detail::select_from(kTokenColumns, "tokens", "WHERE token_hash = ?"));
    st.bind(1, token_hash);
    if (!st.step()) return std::nullopt;
    return read_token(st);
  });
}

std::optional<TokenRow> AuthRepository::token_by_id(std::int64_t id) const {
  return detail::with_purpose("looking up token " + std::to_string(id), [&]() -> std::optional<TokenRow> {
    auto st = db_->prepare(detail::select_from(kTokenColumns, "tokens", "WHERE id = ?"));
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    return read_token(st);
  });
}

std::vector<TokenRow> AuthRepository::list_tokens(int limit, std::int64_t before_id) const {
  return detail::with_purpose("listing tokens", [&] {
    return detail::newest_first(*db_, kTokenColumns, "tokens", limit, before_id, read_token);
  });
}

void AuthRepository::revoke_token(std::int64_t id) {
  const bool found = detail::with_purpose("revoking token " + std::to_string(id), [&] {
    auto st = db_->prepare(
        "UPDATE tokens SET revoked_at_ms = CASE revoked WHEN 0 THEN ?2 ELSE revoked_at_ms END, revoked = 1 "
        "WHERE id = ?1 RETURNING id");
    st.bind(1, id).bind(2, detail::now_ms());
    bool any = false;
    while (st.step()) any = true;
    return any;
  });
  if (!found) throw DbError("cannot revoke token " + std::to_string(id) + ": no such token");
}

// ---- sessions --------------------------------------------------------------------------

void AuthRepository::add_session(const SessionRow& s) {
  if (s.id_hash.empty()) throw DbError("cannot add a session without its id hash");
  detail::with_purpose("adding a session for user " + std::to_string(s.user_id), [&] {
    Database::Transaction tx(*db_);
    const std::int64_t now = detail::now_ms();
    // Expired sessions are never returned; drop them here so the table stays small.
    auto purge = db_->prepare("DELETE FROM sessions WHERE expires_at_ms <= ?");
    purge.bind(1, now).run();
    auto st = db_->prepare(
        "INSERT INTO sessions (id_hash, user_id, csrf_token, created_at_ms, expires_at_ms) VALUES (?, ?, ?, ?, ?)");
    st.bind(1, s.id_hash).bind(2, s.user_id).bind(3, s.csrf_token).bind(4, now).bind(5, s.expires_at_ms).run();
    tx.commit();
  });
}

std::optional<SessionRow> AuthRepository::session(const std::string& id_hash, std::int64_t now_ms) const {
  return detail::with_purpose("looking up a session", [&]() -> std::optional<SessionRow> {
    auto st = db_->prepare(
        "SELECT id_hash, user_id, csrf_token, expires_at_ms FROM sessions WHERE id_hash = ? AND expires_at_ms > ?");
    st.bind(1, id_hash).bind(2, now_ms);
    if (!st.step()) return std::nullopt;
    return SessionRow{st.col_text(0), st.col_int(1), st.col_text(2), st.col_int(3)};
  });
}

void AuthRepository::delete_session(const std::string& id_hash) {
  detail::with_purpose("deleting a session", [&] {
    auto st = db_->prepare("DELETE FROM sessions WHERE id_hash = ?");
    st.bind(1, id_hash).run();
  });
}

// ---- server secret -------------------------------------------------------------------------

std::string AuthRepository::server_secret() {
  return detail::with_purpose("reading the server secret", [&] {
    // Under BEGIN IMMEDIATE: two processes starting at once still agree on one secret.
    Database::Transaction tx(*db_);
    {
      auto st = db_->prepare("SELECT value FROM settings WHERE key = ?");
      st.bind(1, kServerSecretKey);
      if (st.step()) return st.col_text(0);
    }
    std::array<std::uint8_t, 32> secret{};
    randombytes_buf(secret.data(), secret.size());
    std::string hex = detail::to_hex(secret);
    sodium_memzero(secret.data(), secret.size());
    auto ins = db_->prepare("INSERT INTO settings (key, value) VALUES (?, ?)");
    ins.bind(1, kServerSecretKey).bind(2, hex).run();
    tx.commit();
    return hex;
  });
}

}  // namespace navcal::db
