#include "idempotency.hpp"
#include "../common/sha256_hex.hpp"

#include <sodium.h>
#include <spdlog/spdlog.h>

#include <array>
#include <nlohmann/json.hpp>

#include "navcal/api/json_mapping.hpp"

namespace navcal::server {

using nlohmann::json;

namespace {

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

using detail::sha256_hex;

HttpResponse key_reused(const std::string& key, std::string_view path) {
  return Router::problem(422, "Unprocessable Content",
                         "Idempotency-Key '" + key +
                             "' was already used with a different body; use a new key for a new request",
                         "Idempotency-Key", path);
}

HttpResponse replay(const db::IdempotencyRow& row) {
  HttpResponse r;
  r.status = row.status;
  const json headers = json::parse(row.headers_json, nullptr, false);
  if (headers.is_array())
    for (const auto& h : headers)
      if (h.is_array() && h.size() == 2 && h[0].is_string() && h[1].is_string())
        r.set_header(h[0].get<std::string>(), h[1].get<std::string>());
  r.body = row.body;
  r.set_header("Idempotency-Replayed", "true");
  return r;
}

}  // namespace

IdempotencyStore::IdempotencyStore(std::shared_ptr<db::Database> db, std::chrono::milliseconds window,
                                   std::size_t max_entries)
    : repo_(std::move(db)), window_(window), max_entries_(max_entries) {}

HttpResponse IdempotencyStore::once(const Principal& who, const std::string& key, std::string_view request,
                                    std::string_view path, const std::function<HttpResponse()>& run) {
  const std::string credential = credential_id(who);
  const std::string hash = sha256_hex(request);
  const std::string slot = credential + '\n' + key;
  {
    std::lock_guard lk(m_);
    if (const auto it = running_.find(slot); it != running_.end()) {
      if (it->second != hash) return key_reused(key, path);
      return Router::problem(409, "Conflict",
                             "a request with Idempotency-Key '" + key + "' is still being processed; retry in a moment",
                             "Idempotency-Key", path);
    }
    if (const auto row = repo_.find(credential, key, now_ms() - window_.count())) {
      if (row->request_hash != hash) return key_reused(key, path);
      return replay(*row);
    }
    running_.emplace(slot, hash);
  }
  // Forgotten as running only after the response is stored, so a retry in
  // between sees one or the other.
  struct Forget {
    IdempotencyStore& s;
    const std::string& slot;
    ~Forget() {
      std::lock_guard lk(s.m_);
      s.running_.erase(slot);
    }
  } forget{*this, slot};

  HttpResponse r = run();
  if (r.status >= 500) return r;
  json headers = json::array();
  for (const auto& [name, value] : r.headers) headers.push_back({name, value});
  const std::int64_t now = now_ms();
  try {
    repo_.put(db::IdempotencyRow{credential, key, hash, r.status, api::to_text(headers), r.body, now},
              now - window_.count(), max_entries_);
  } catch (const std::exception& e) {
    // The work is done: answering it is more useful than a 500 the client would retry.
    spdlog::error("Idempotency-Key '{}' of {}: the response could not be stored, so a retry would run again: {}", key,
                  credential, e.what());
  }
  return r;
}

}  // namespace navcal::server
