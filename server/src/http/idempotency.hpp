#pragma once
// Idempotency-Key: a retried POST gets the first response again instead of
// doing the work twice. Replays are kept in the database (db::IdempotencyRepository)
// per credential, so they survive a restart; a request still running is known
// to this process only.
#include <chrono>
#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include "navcal/db/idempotency.hpp"
#include "navcal/server/routes.hpp"

namespace navcal::server {

class IdempotencyStore {
 public:
  /// A key is remembered for `window` and at most `max_entries` keys are kept (the oldest go first).
  IdempotencyStore(std::shared_ptr<db::Database> db, std::chrono::milliseconds window, std::size_t max_entries);

  /// Runs `run` once for `who` and `key`. Within the window, the same key with
  /// the same `request` (the canonical text of what was asked) replays the
  /// stored response with `Idempotency-Replayed: true`; with another request it
  /// is a 422, and while the first is still running a 409. A 5xx or an
  /// exception is not kept: the client may retry it.
  HttpResponse once(const Principal& who, const std::string& key, std::string_view request, std::string_view path,
                    const std::function<HttpResponse()>& run);

 private:
  db::IdempotencyRepository repo_;
  std::chrono::milliseconds window_;
  std::size_t max_entries_;
  std::mutex m_;
  std::map<std::string, std::string> running_;  ///< credential + '\n' + key → request hash
};

}  // namespace navcal::server
