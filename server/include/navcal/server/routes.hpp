#pragma once
// Request handling as a plain function: HttpRequest → HttpResponse over the services.
// No sockets here; the Beast sessions (server/src/http/server.cpp) translate and call
// Router::handle on their strand, and tests call it directly.
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "navcal/server/auth.hpp"

namespace navcal::server {
namespace jobs { class JobService; class Refusal; }
class IdempotencyStore;
class AdminRoutes;

struct HttpRequest {
  std::string method;  ///< "GET", "POST", …
  std::string target;  ///< as sent: "/api/v1/jobs?limit=10"
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;

  /// First header with this name (case-insensitive); nullopt when absent.
  std::optional<std::string_view> header(std::string_view name) const;
};

struct HttpResponse {
  int status = 200;
  std::vector<std::pair<std::string, std::string>> headers;  ///< Content-Type is one of them
  std::string body;
  /// Set by the router when the connection must not be reused (e.g. after 413).
  bool close_connection = false;

  std::optional<std::string_view> header(std::string_view name) const;
  void set_header(std::string name, std::string value);
};

struct RouterConfig {
  std::string web_root;                          ///< the built web UI (web/dist); "" → none
  std::size_t max_body_bytes = 1024 * 1024;      ///< body cap for /api (the sessions enforce it)
  std::size_t max_upload_bytes = 256u << 20;     ///< body cap of a road-log upload (…/uploads/{log})
  std::chrono::hours idempotency_window{24};     ///< how long an Idempotency-Key is remembered (in the database)
  std::size_t idempotency_max_entries = 10'000;  ///< oldest keys are forgotten beyond this
};

/// Percent-decodes a URL path ("%2e" → "."); nullopt for a malformed escape or "%00".
std::optional<std::string> percent_decode(std::string_view s);

/// Whether the Origin header's authority equals the Host header (case-insensitive).
/// Absent Origin → true (not a cross-site browser request); absent Host → false.
bool origin_matches_host(const HttpRequest& req);

class Router {
 public:
  /// Idempotency-Key replays and the admin routes' webhooks live in auth's database.
  Router(RouterConfig config, jobs::JobService& jobs, Auth& auth);
  ~Router();
  Router(const Router&) = delete;
  Router& operator=(const Router&) = delete;

  /// Every route of the REST API and the static files. Never throws: failures become
  /// problem responses (unexpected exceptions are logged and answered with a 500).
  HttpResponse handle(const HttpRequest& req);

  /// The WebSocket handshake on /api/v1/ws: the principal to open the session for, or
  /// the response refusing the upgrade (401 without credentials, 403 for an Origin that
  /// does not match the Host).
  std::variant<Principal, HttpResponse> authorize_websocket(const HttpRequest& req);

  /// The body cap of a request target: max_upload_bytes for a road-log upload, else max_body_bytes.
  std::size_t body_limit_for(std::string_view target) const;

  /// Before the body of a request with a large cap (an upload) is read: the
  /// refusal (405, 401, 403; the connection is then closed) when its header
  /// does not admit it, so that no one without the right sends megabytes.
  std::optional<HttpResponse> admit_large_body(const HttpRequest& header_only);

  /// 413 for a body over the limit (the session detects it while reading).
  HttpResponse payload_too_large(const HttpRequest& req) const;

  /// A problem response: application/problem+json with status, title, detail and,
  /// when not empty, field.
  static HttpResponse problem(int status, std::string_view title, std::string_view detail,
                              std::string_view field = {}, std::string_view instance = {});

  const RouterConfig& config() const { return config_; }

 private:
  struct Route;

  HttpResponse dispatch(const HttpRequest& req, std::string_view path, std::string_view query);
  HttpResponse serve_static(const HttpRequest& req, std::string_view path);
  /// What the engine refused, as problem+json: the refusal's kind gives the status.
  static HttpResponse refused(const jobs::Refusal& e, std::string_view path);
  std::variant<Principal, HttpResponse> authenticate(const HttpRequest& req, std::string_view path);

  HttpResponse create_job(const HttpRequest& req, const Principal& who, std::string_view path);

  RouterConfig config_;
  jobs::JobService& jobs_;
  Auth& auth_;
  std::unique_ptr<IdempotencyStore> idem_;  ///< POST /jobs replays, per credential
  std::unique_ptr<AdminRoutes> admin_;      ///< /api/v1/admin/…
};

}  // namespace navcal::server
