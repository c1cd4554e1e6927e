#include "navcal/server/routes.hpp"

#include "navcal/server/jobs/registers.hpp"

#include <sodium.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "navcal/api/json_mapping.hpp"
#include "navcal/api/openapi.hpp"
#include "navcal/api/problem.hpp"
#include "navcal/drivers/formats/json_text.hpp"
#include "navcal/server/jobs/job_service.hpp"
#include "navcal/server/jobs/refusal.hpp"
#include "navcal/server/version.hpp"
#include "admin_routes.hpp"
#include "idempotency.hpp"
#include "request_helpers.hpp"

namespace navcal::server {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace rest;

namespace {

constexpr std::string_view kApiPrefix = "/api/v1";
constexpr std::string_view kSessionCookie = "navcal_session";

char lower(char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return lower(x) == lower(y);
         });
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool constant_time_equal(std::string_view a, std::string_view b) {
  return a.size() == b.size() && !a.empty() && sodium_memcmp(a.data(), b.data(), a.size()) == 0;
}

std::optional<std::string> cookie(const HttpRequest& req, std::string_view name) {
  for (const auto& [k, v] : req.headers) {
    if (!iequals(k, "cookie")) continue;
    for (auto part : split(v, ';')) {
      part = trim(part);
      const auto eq = part.find('=');
      if (eq != std::string_view::npos && part.substr(0, eq) == name) return std::string(part.substr(eq + 1));
    }
  }
  return std::nullopt;
}

bool is_unsafe(std::string_view method) {
  return method == "POST" || method == "PUT" || method == "PATCH" || method == "DELETE";
}

std::string session_cookie_header(const HttpRequest& req, const std::string& value, std::int64_t max_age_s) {
  std::string c = std::string(kSessionCookie) + "=" + value + "; HttpOnly; SameSite=Strict; Path=/; Max-Age=" +
                  std::to_string(max_age_s);
  // Behind the TLS reverse proxy (deploy/) the cookie must not travel over plain HTTP.
  if (auto proto = req.header("X-Forwarded-Proto"); proto && iequals(trim(*proto), "https")) c += "; Secure";
  return c;
}

json user_json(const Principal& p) { return {{"username", p.name}, {"role", p.role}}; }

std::string mime_type(const fs::path& p) {
  static const std::map<std::string, std::string> types = {
      {".html", "text/html; charset=utf-8"},  {".htm", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"}, {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},    {".json", "application/json"},
      {".map", "application/json"},           {".webmanifest", "application/manifest+json"},
      {".svg", "image/svg+xml"},              {".png", "image/png"},
      {".jpg", "image/jpeg"},                 {".jpeg", "image/jpeg"},
      {".gif", "image/gif"},                  {".webp", "image/webp"},
      {".ico", "image/vnd.microsoft.icon"},   {".woff", "font/woff"},
      {".woff2", "font/woff2"},               {".ttf", "font/ttf"},
      {".otf", "font/otf"},                   {".txt", "text/plain; charset=utf-8"},
      {".wasm", "application/wasm"},          {".pdf", "application/pdf"},
      {".xml", "application/xml"},            {".yaml", "application/yaml"},
      {".yml", "application/yaml"},           {".csv", "text/csv; charset=utf-8"},
  };
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), lower);
  const auto it = types.find(ext);
  return it == types.end() ? "application/octet-stream" : it->second;
}

std::string html_escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

HttpResponse web_ui_not_built(const std::string& web_root) {
  HttpResponse r;
  r.status = 200;
  r.set_header("Content-Type", "text/html; charset=utf-8");
  r.set_header("Cache-Control", "no-cache");
  r.body = "<!doctype html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>navcal: web UI not built</title>"
           "</head>\n<body style=\"font-family: sans-serif; max-width: 42em; margin: 3em auto\">\n"
           "<h1>navcal " + std::string(version()) + "</h1>\n"
           "<p>The server is running, but the web UI has not been built: there is no directory <code>" +
           html_escape(web_root.empty() ? std::string("(no web root configured)") : web_root) +
           "</code>.</p>\n<p>Build it from the source tree with</p>\n"
           "<pre>npm --prefix web ci &amp;&amp; npm --prefix web run build</pre>\n"
           "<p>which writes <code>web/dist</code>; point the server's web root at it if it runs from elsewhere, "
           "then reload this page.</p>\n"
           "<p>The REST API is available meanwhile under <code>/api/v1</code>; its description is at "
           "<a href=\"/api/v1/openapi.yaml\">/api/v1/openapi.yaml</a>.</p>\n</body>\n</html>\n";
  return r;
}

HttpResponse unauthorized(std::string_view detail, bool invalid_token = false) {
  auto r = Router::problem(401, "Unauthorized", detail);
  r.set_header("WWW-Authenticate", invalid_token ? "Bearer error=\"invalid_token\"" : "Bearer");
  return r;
}

}  // namespace

// ---- request/response helpers -------------------------------------------------------

std::optional<std::string_view> HttpRequest::header(std::string_view name) const {
  for (const auto& [k, v] : headers)
    if (iequals(k, name)) return std::string_view(v);
  return std::nullopt;
}

std::optional<std::string_view> HttpResponse::header(std::string_view name) const {
  for (const auto& [k, v] : headers)
    if (iequals(k, name)) return std::string_view(v);
  return std::nullopt;
}

void HttpResponse::set_header(std::string name, std::string value) {
  for (auto& [k, v] : headers)
    if (iequals(k, name)) {
      v = std::move(value);
      return;
    }
  headers.emplace_back(std::move(name), std::move(value));
}

std::optional<std::string> percent_decode(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '%') {
      out += s[i];
      continue;
    }
    if (i + 2 >= s.size()) return std::nullopt;
    auto hex = [](char c) -> int {
      if (c >= '0' && c <= '9') return c - '0';
      if (c >= 'a' && c <= 'f') return c - 'a' + 10;
      if (c >= 'A' && c <= 'F') return c - 'A' + 10;
      return -1;
    };
    const int hi = hex(s[i + 1]), lo = hex(s[i + 2]);
    if (hi < 0 || lo < 0) return std::nullopt;
    const char c = static_cast<char>(hi * 16 + lo);
    if (c == '\0') return std::nullopt;
    out += c;
    i += 2;
  }
  return out;
}

bool origin_matches_host(const HttpRequest& req) {
  const auto origin = req.header("Origin");
  if (!origin) return true;
  const auto host = req.header("Host");
  if (!host) return false;
  std::string_view o = trim(*origin);
  const auto scheme = o.find("://");
  if (scheme == std::string_view::npos) return false;  // includes "null"
  o.remove_prefix(scheme + 3);
  if (const auto slash = o.find('/'); slash != std::string_view::npos) o = o.substr(0, slash);
  return !o.empty() && iequals(o, trim(*host));
}

// ---- Router -------------------------------------------------------------------------------

Router::Router(RouterConfig config, jobs::JobService& jobs, Auth& auth)
    : config_(std::move(config)),
      jobs_(jobs),
      auth_(auth),
      idem_(std::make_unique<IdempotencyStore>(auth.database(), config_.idempotency_window,
                                               config_.idempotency_max_entries)),
      admin_(std::make_unique<AdminRoutes>(auth.database(), auth)) {}

Router::~Router() = default;

namespace {
int http_status(jobs::RefusalKind k) {
  switch (k) {
    case jobs::RefusalKind::Invalid: return 400;
    case jobs::RefusalKind::NotFound: return 404;
    case jobs::RefusalKind::Conflict: return 409;
  }
  return 400;
}
}  // namespace

HttpResponse Router::refused(const jobs::Refusal& e, std::string_view path) {
  return problem(http_status(e.kind()), e.title(), e.what(), e.field(), path);
}

HttpResponse Router::problem(int status, std::string_view title, std::string_view detail, std::string_view field,
                             std::string_view instance) {
  if (status < 400 || status > 599) status = 500;
  api::Problem p;
  p.status = status;
  p.title = std::string(title);
  p.detail = std::string(detail);
  p.field = std::string(field);
  p.instance = std::string(instance);
  HttpResponse r;
  r.status = status;
  r.set_header("Content-Type", std::string(api::kProblemContentType));
  r.body = api::to_text(api::problem_json(p));
  return r;
}

std::size_t Router::body_limit_for(std::string_view target) const {
  // Only the road-log uploads take more than a JSON body: /api/v1/jobs/{id}/uploads/{log}.
  const std::string_view path = target.substr(0, target.find('?'));
  const std::string_view prefix = "/api/v1/jobs/";
  if (path.starts_with(prefix)) {
    const auto rest = path.substr(prefix.size());
    const auto slash = rest.find('/');
    if (slash != std::string_view::npos && slash > 0 && rest.substr(slash).starts_with("/uploads/") &&
        rest.find('/', slash + 9) == std::string_view::npos)
      return config_.max_upload_bytes;
  }
  return config_.max_body_bytes;
}

HttpResponse Router::payload_too_large(const HttpRequest& req) const {
  const std::size_t limit = body_limit_for(req.target);
  auto r = problem(413, "Content Too Large",
                   "the request body is over the limit of " + std::to_string(limit) + " bytes (" +
                       std::to_string(limit / (1024 * 1024)) + " MiB): " +
                       (limit == config_.max_upload_bytes && limit != config_.max_body_bytes
                            ? "split the log, or start navcal serve with a larger --max-upload-mb"
                            : "send a smaller body"),
                   "", req.target.substr(0, req.target.find('?')));
  r.close_connection = true;
  return r;
}

HttpResponse Router::handle(const HttpRequest& req) {
  const std::string_view target = req.target;
  const auto qpos = target.find('?');
  const std::string_view path = target.substr(0, qpos);
  const std::string_view query = qpos == std::string_view::npos ? std::string_view{} : target.substr(qpos + 1);
  const bool api = path == "/api" || path.starts_with("/api/");
  HttpResponse r;
  try {
    // The sessions refuse an oversized body while reading it; this holds the cap for
    // every other caller of handle() too.
    if (req.body.size() > body_limit_for(path)) r = payload_too_large(req);
    else r = api ? dispatch(req, path, query) : serve_static(req, path);
  } catch (const jobs::Refusal& e) {
    r = refused(e, path);
  } catch (const std::exception& e) {
    std::array<unsigned char, 6> ref_bytes{};
    randombytes_buf(ref_bytes.data(), ref_bytes.size());
    std::string ref(ref_bytes.size() * 2 + 1, '\0');
    sodium_bin2hex(ref.data(), ref.size(), ref_bytes.data(), ref_bytes.size());
    ref.pop_back();
    spdlog::error("{} {} failed (reference {}): {}", req.method, path, ref, e.what());
    r = problem(500, "Internal Server Error",
                "the server failed to handle this request (reference " + ref +
                    "); retry later, and if it persists give the reference to the administrator, "
                    "whose server log has the details");
  }
  if (api && !r.header("Cache-Control")) r.set_header("Cache-Control", "no-store");
  r.set_header("X-Content-Type-Options", "nosniff");
  return r;
}

std::variant<Principal, HttpResponse> Router::authenticate(const HttpRequest& req, std::string_view path) {
  if (const auto authz = req.header("Authorization")) {
    const std::string_view v = trim(*authz);
    if (v.size() < 7 || !iequals(v.substr(0, 7), "bearer "))
      return unauthorized("the Authorization header must be 'Bearer <token>'");
    if (auto p = auth_.authenticate_bearer(std::string(trim(v.substr(7))))) return *p;
    return unauthorized("the bearer token is unknown or revoked; ask an administrator for a new one "
                        "(POST /api/v1/admin/tokens, or navcal token create --data-dir DIR --role ROLE on the server)",
                        true);
  }
  if (const auto c = cookie(req, kSessionCookie)) {
    auto p = auth_.authenticate_session(*c);
    if (!p) {
      auto r = unauthorized("the session has expired or was closed; log in again (POST /api/v1/auth/login)");
      r.set_header("Set-Cookie", session_cookie_header(req, "", 0));
      return r;
    }
    if (is_unsafe(req.method)) {
      const auto token = req.header("X-CSRF-Token");
      if (!token || !constant_time_equal(trim(*token), p->csrf_token))
        return problem(403, "Forbidden",
                       "a cookie-authenticated " + req.method +
                           " needs the header X-CSRF-Token with the session's csrf_token "
                           "(from the login response or GET /api/v1/auth/me)",
                       "X-CSRF-Token", path);
      if (!origin_matches_host(req))
        return problem(403, "Forbidden", "the Origin header does not match the Host; cross-site requests are refused",
                       "Origin", path);
    }
    return *p;
  }
  return unauthorized("credentials required: log in (POST /api/v1/auth/login) or send "
                      "'Authorization: Bearer <token>'");
}

std::variant<Principal, HttpResponse> Router::authorize_websocket(const HttpRequest& req) {
  if (!origin_matches_host(req))
    return problem(403, "Forbidden",
                   "the Origin header does not match the Host; the WebSocket is only open to this server's own "
                   "pages and to clients that send no Origin",
                   "Origin", "/api/v1/ws");
  auto a = authenticate(req, "/api/v1/ws");
  if (auto* r = std::get_if<HttpResponse>(&a)) {
    r->set_header("Cache-Control", "no-store");
    r->set_header("X-Content-Type-Options", "nosniff");
  }
  return a;
}

std::optional<HttpResponse> Router::admit_large_body(const HttpRequest& req) {
  const std::string_view path = std::string_view(req.target).substr(0, req.target.find('?'));
  if (req.method != "POST") {
    auto r = problem(405, "Method Not Allowed", req.method + " is not allowed on " + std::string(path) + "; allowed: POST", "", path);
    r.set_header("Allow", "POST");
    r.close_connection = true;
    return r;
  }
  auto who = authenticate(req, path);
  if (auto* r = std::get_if<HttpResponse>(&who)) {
    r->close_connection = true;
    return std::move(*r);
  }
  const Principal& p = std::get<Principal>(who);
  if (!Auth::role_at_least(p.role, "operator")) {
    auto r = problem(403, "Forbidden", "this needs the role operator or above; '" + p.name + "' is " + p.role, "", path);
    r.close_connection = true;
    return r;
  }
  return std::nullopt;
}

struct Router::Route {
  enum Id {
    none, health, openapi, login, logout, me, stations, station, jobs, job, job_results, job_record, job_cancel,
    job_steps, job_streams, job_stream_csv, job_resume, job_close, job_prompts, job_prompt, job_upload, job_environment, register_list,
    register_entry, ws
  } id = none;
  std::string allow;  ///< the Allow header: methods this path accepts
  std::string param;  ///< the path parameter (raw)
};

HttpResponse Router::dispatch(const HttpRequest& req, std::string_view path, std::string_view query) {
  if (!path.starts_with(kApiPrefix) || (path.size() > kApiPrefix.size() && path[kApiPrefix.size()] != '/'))
    return problem(404, "Not Found",
                   "no such API: '" + std::string(path) + "'; the API is under /api/v1 (see /api/v1/openapi.yaml)",
                   "", path);
  const auto seg = split(path.substr(std::min(path.size(), kApiPrefix.size() + 1)), '/');
  Route rt;
  const auto n = seg.size();
  if (n >= 1 && seg[0] == "admin")
    return admin_->handle(req, path, query, [&] { return authenticate(req, path); });
  auto is = [&](std::size_t i, std::string_view s) { return i < n && seg[i] == s; };
  const bool param_ok = n >= 2 && !seg[1].empty();
  if (n == 1 && is(0, "health")) rt = {Route::health, "GET, HEAD", ""};
  else if (n == 1 && is(0, "openapi.yaml")) rt = {Route::openapi, "GET, HEAD", ""};
  else if (n == 2 && is(0, "auth") && is(1, "login")) rt = {Route::login, "POST", ""};
  else if (n == 2 && is(0, "auth") && is(1, "logout")) rt = {Route::logout, "POST", ""};
  else if (n == 2 && is(0, "auth") && is(1, "me")) rt = {Route::me, "GET, HEAD", ""};
  else if (n == 1 && is(0, "stations")) rt = {Route::stations, "GET, HEAD", ""};
  else if (n == 2 && is(0, "stations") && param_ok) rt = {Route::station, "GET, HEAD", std::string(seg[1])};
  else if (n == 1 && is(0, "jobs")) rt = {Route::jobs, "GET, HEAD, POST", ""};
  else if (n == 2 && is(0, "jobs") && param_ok) rt = {Route::job, "GET, HEAD", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "results"))
    rt = {Route::job_results, "GET, HEAD", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "record.csv"))
    rt = {Route::job_record, "GET, HEAD", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "cancel"))
    rt = {Route::job_cancel, "POST", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "resume"))
    rt = {Route::job_resume, "POST", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "close"))
    rt = {Route::job_close, "POST", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "steps"))
    rt = {Route::job_steps, "GET, HEAD", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "streams"))
    rt = {Route::job_streams, "GET, HEAD", std::string(seg[1])};
  else if (n == 4 && is(0, "jobs") && param_ok && is(2, "streams") && seg[3].size() > 4 && seg[3].ends_with(".csv"))
    rt = {Route::job_stream_csv, "GET, HEAD", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "prompts"))
    rt = {Route::job_prompts, "GET, HEAD", std::string(seg[1])};
  else if (n == 4 && is(0, "jobs") && param_ok && is(2, "prompts") && !seg[3].empty())
    rt = {Route::job_prompt, "POST", std::string(seg[1])};
  else if (n == 3 && is(0, "jobs") && param_ok && is(2, "environment"))
    rt = {Route::job_environment, "POST", std::string(seg[1])};
  else if (n == 4 && is(0, "jobs") && param_ok && is(2, "uploads") && !seg[3].empty())
    rt = {Route::job_upload, "POST", std::string(seg[1])};
  else if (n == 1 && jobs::is_register(std::string(seg[0]))) rt = {Route::register_list, "GET, HEAD, POST", ""};
  else if (n == 2 && jobs::is_register(std::string(seg[0])) && param_ok)
    rt = {Route::register_entry, "GET, HEAD, PATCH", std::string(seg[1])};
  else if (n == 1 && is(0, "ws")) rt = {Route::ws, "GET", ""};

  if (rt.id == Route::none)
    return problem(404, "Not Found",
                   "no such API route: '" + std::string(path) + "'; the routes are listed in /api/v1/openapi.yaml",
                   "", path);
  const std::string method = req.method == "HEAD" ? std::string("GET") : req.method;
  bool allowed = false;
  for (auto m : split(rt.allow, ','))
    if (trim(m) == method) allowed = true;
  if (!allowed) {
    auto r = problem(405, "Method Not Allowed",
                     req.method + " is not allowed on " + std::string(path) + "; allowed: " + rt.allow, "", path);
    r.set_header("Allow", rt.allow);
    return r;
  }

  // Routes without credentials.
  if (rt.id == Route::health) return json_response(200, {{"status", "ok"}, {"version", std::string(version())}});
  if (rt.id == Route::login) {
    if (!origin_matches_host(req))
      return problem(403, "Forbidden", "the Origin header does not match the Host; log in from this server's own page",
                     "Origin", path);
    auto body = parse_object_body(req);
    if (auto* r = std::get_if<HttpResponse>(&body)) return std::move(*r);
    const json& j = std::get<json>(body);
    for (const char* f : {"username", "password"}) {
      const auto it = j.find(f);
      if (it == j.end() || !it->is_string() || it->get_ref<const std::string&>().empty())
        return problem(400, "Bad Request", std::string("'") + f + "' is required and must be a non-empty string",
                       std::string("/") + f, path);
    }
    auto result = auth_.login(j["username"].get<std::string>(), j["password"].get<std::string>());
    if (!result) return unauthorized("wrong username or password");
    auto r = json_response(200, {{"user", user_json(result->principal)}, {"csrf_token", result->principal.csrf_token}});
    r.set_header("Set-Cookie", session_cookie_header(req, result->session_cookie, Auth::kSessionLifetimeS));
    return r;
  }

  auto who_or = authenticate(req, path);
  if (auto* r = std::get_if<HttpResponse>(&who_or)) return std::move(*r);
  const Principal& who = std::get<Principal>(who_or);
  auto need_operator = [&]() -> std::optional<HttpResponse> {
    if (Auth::role_at_least(who.role, "operator")) return std::nullopt;
    return problem(403, "Forbidden", "this needs the role operator or above; '" + who.name + "' is " + who.role, "",
                   path);
  };
  auto id_of = [&](std::string_view param) { return parse_id(param, "id"); };

  switch (rt.id) {
    case Route::openapi: {
      HttpResponse r;
      r.set_header("Content-Type", "application/yaml; charset=utf-8");
      r.set_header("Cache-Control", "no-cache");
      r.body = std::string(api::openapi_yaml());
      return r;
    }
    case Route::logout: {
      if (const auto c = cookie(req, kSessionCookie)) auth_.logout(*c);
      HttpResponse r;
      r.status = 204;
      r.set_header("Set-Cookie", session_cookie_header(req, "", 0));
      return r;
    }
    case Route::me:
      if (who.kind == Principal::Kind::token)
        return json_response(200, {{"token", {{"name", who.name}, {"role", who.role}}}});
      return json_response(200, {{"user", user_json(who)}, {"csrf_token", who.csrf_token}});
    case Route::stations: return json_response(200, jobs_.stations());
    case Route::station: {
      const auto decoded = percent_decode(rt.param);
      if (!decoded)
        return problem(400, "Bad Request", "path parameter 'id' has a malformed percent-escape", "id", path);
      return json_response(200, jobs_.station(*decoded));
    }
    case Route::jobs: {
      if (method == "POST") {
        if (auto denied = need_operator()) return std::move(*denied);
        return create_job(req, who, path);
      }
      const auto limit = parse_limit(query, path);
      if (const auto* r = std::get_if<HttpResponse>(&limit)) return *r;
      return json_response(200, jobs_.list(std::get<int>(limit), query_param(query, "cursor").value_or("")));
    }
    case Route::job:
    case Route::job_results:
    case Route::job_record:
    case Route::job_steps:
    case Route::job_streams:
    case Route::job_stream_csv:
    case Route::job_resume:
    case Route::job_close:
    case Route::job_prompts:
    case Route::job_prompt:
    case Route::job_upload:
    case Route::job_environment:
    case Route::job_cancel: {
      auto id = id_of(rt.param);
      if (auto* r = std::get_if<HttpResponse>(&id)) {
        r->set_header("Cache-Control", "no-store");
        return std::move(*r);
      }
      const std::int64_t job_id = std::get<std::int64_t>(id);
      if (rt.id == Route::job) return json_response(200, jobs_.get(job_id));
      if (rt.id == Route::job_results) return json_response(200, jobs_.results(job_id));
      if (rt.id == Route::job_steps) return json_response(200, jobs_.steps(job_id));
      if (rt.id == Route::job_streams) return json_response(200, jobs_.streams(job_id));
      if (rt.id == Route::job_prompts) return json_response(200, jobs_.prompts(job_id));
      if (rt.id == Route::job_stream_csv) {
        const std::string file(seg[3]);
        const std::string name = file.substr(0, file.size() - 4);
        std::int64_t from_ns = std::numeric_limits<std::int64_t>::min(), to_ns = std::numeric_limits<std::int64_t>::max();
        for (const auto& [key, target] : {std::pair{"from_ns", &from_ns}, std::pair{"to_ns", &to_ns}}) {
          const auto v = query_param(query, key);
          if (!v) continue;
          std::int64_t x = 0;
          const auto [p, ec] = std::from_chars(v->data(), v->data() + v->size(), x);
          if (ec != std::errc() || p != v->data() + v->size() || v->empty())
            return problem(400, "Bad Request",
                           std::string(key) + " must be an integer time tag in ns since the GPS epoch, got '" + *v + "'",
                           key, path);
          *target = x;
        }
        HttpResponse r;
        r.status = 200;
        r.body = jobs_.stream_csv(job_id, name, from_ns, to_ns);
        r.set_header("Content-Type", "text/csv; charset=utf-8");
        r.set_header("Content-Disposition",
                     "attachment; filename=\"navcal-job-" + std::to_string(job_id) + "-" + name + ".csv\"");
        r.set_header("Cache-Control", "no-store");
        return r;
      }
      if (rt.id == Route::job_record) {
        HttpResponse r;
        r.status = 200;
        r.body = jobs_.record_csv(job_id);
        r.set_header("Content-Type", "text/csv; charset=utf-8");
        r.set_header("Content-Disposition", "attachment; filename=\"navcal-job-" + std::to_string(job_id) + "-record.csv\"");
        r.set_header("Cache-Control", "no-store");
        return r;
      }
      if (auto denied = need_operator()) return std::move(*denied);
      if (rt.id == Route::job_resume) return json_response(200, jobs_.resume(job_id, who.name));
      if (rt.id == Route::job_environment) {
        auto body = parse_object_body(req);
        if (auto* r = std::get_if<HttpResponse>(&body)) return std::move(*r);
        const json& b = std::get<json>(body);
        for (auto it = b.begin(); it != b.end(); ++it)
          if (it.key() != "temperature_c" && it.key() != "humidity_pct")
            return problem(400, "Bad Request", "unknown field '" + it.key() + "' (allowed here: temperature_c, humidity_pct)",
                           "/" + it.key(), path);
        double v[2] = {0, 0};
        const std::pair<const char*, std::pair<double, double>> fields[2] = {{"temperature_c", {-40, 85}}, {"humidity_pct", {0, 100}}};
        for (int i = 0; i < 2; ++i) {
          const auto f = b.find(fields[i].first);
          if (f == b.end() || !f->is_number() || !(f->get<double>() >= fields[i].second.first && f->get<double>() <= fields[i].second.second))
            return problem(400, "Bad Request",
                           std::string("'") + fields[i].first + "' is required: a number within " + json(fields[i].second.first).dump() +
                               "…" + json(fields[i].second.second).dump(),
                           std::string("/") + fields[i].first, path);
          v[i] = f->get<double>();
        }
        return json_response(201, jobs_.enter_environment(job_id, v[0], v[1], who.name));
      }
      if (rt.id == Route::job_upload) {
        const std::string format = query_param(query, "format").value_or("auto");
        std::optional<long> gps_week;
        if (const auto w = query_param(query, "gps_week")) {
          long x = 0;
          const auto [p, ec] = std::from_chars(w->data(), w->data() + w->size(), x);
          if (ec != std::errc() || p != w->data() + w->size() || w->empty() || x < 0 || x > 9999)
            return problem(400, "Bad Request", "gps_week must be a whole GPS week number 0…9999, got '" + *w + "'", "gps_week", path);
          gps_week = x;
        }
        return json_response(201, jobs_.upload_road_log(job_id, std::string(seg[3]), req.body, format, gps_week, who.name));
      }
      if (rt.id == Route::job_prompt) {
        const auto pid = percent_decode(seg[3]);
        if (!pid) return problem(400, "Bad Request", "path parameter 'pid' has a malformed percent-escape", "pid", path);
        auto body = parse_object_body(req);
        if (auto* r = std::get_if<HttpResponse>(&body)) return std::move(*r);
        const json& b = std::get<json>(body);
        for (auto it = b.begin(); it != b.end(); ++it)
          if (it.key() != "answer" && it.key() != "remark")
            return problem(400, "Bad Request", "unknown field '" + it.key() + "' (allowed here: answer, remark)",
                           "/" + it.key(), path);
        const auto answer = b.find("answer");
        if (answer == b.end() || !answer->is_string() || answer->get_ref<const std::string&>().empty())
          return problem(400, "Bad Request", "'answer' is required and must be one of the prompt's choices", "/answer", path);
        std::string remark;
        if (const auto r = b.find("remark"); r != b.end()) {
          if (!r->is_string() || r->get_ref<const std::string&>().size() > 2000)
            return problem(400, "Bad Request", "'remark' must be a string of at most 2000 characters", "/remark", path);
          remark = r->get<std::string>();
        }
        return json_response(200, jobs_.answer_prompt(job_id, *pid, answer->get<std::string>(), remark, who.name));
      }
      if (rt.id == Route::job_close) {
        auto body = parse_object_body(req);
        if (auto* r = std::get_if<HttpResponse>(&body)) return std::move(*r);
        const json& b = std::get<json>(body);
        for (auto it = b.begin(); it != b.end(); ++it)
          if (it.key() != "reason")
            return problem(400, "Bad Request", "unknown field '" + it.key() + "' (allowed here: reason)", "/" + it.key(), path);
        const auto reason = b.find("reason");
        if (reason == b.end() || !reason->is_string() || reason->get<std::string>().empty() ||
            reason->get<std::string>().size() > 2000)
          return problem(400, "Bad Request", "a reason (a string of 1–2000 characters) is needed to close a job", "/reason",
                         path);
        return json_response(200, jobs_.close(job_id, who.name, reason->get<std::string>()));
      }
      // The job service audits the cancel, once.
      return json_response(200, jobs_.cancel(job_id, who.name));
    }
    case Route::register_list:
    case Route::register_entry: {
      const std::string reg(seg[0]);
      auto& registers = jobs_.registers();
      if (method != "GET") {
        // Standards belong to the lab's quality system: admins keep them.
        const std::string need = reg == "standards" ? "admin" : "operator";
        if (!Auth::role_at_least(who.role, need))
          return problem(403, "Forbidden", "changing " + reg + " needs the role " + need + " or above; '" + who.name + "' is " + who.role,
                         "", path);
      }
      if (rt.id == Route::register_list) {
        if (method == "POST") {
          auto body = parse_object_body(req);
          if (auto* r = std::get_if<HttpResponse>(&body)) return std::move(*r);
          const json created = registers.create(reg, std::get<json>(body), who.name);
          auto r = json_response(201, created);
          r.set_header("Location", std::string(kApiPrefix) + "/" + reg + "/" + std::to_string(created["id"].get<std::int64_t>()));
          return r;
        }
        const auto limit = parse_limit(query, path);
        if (const auto* r = std::get_if<HttpResponse>(&limit)) return *r;
        return json_response(200, registers.list(reg, std::get<int>(limit), query_param(query, "cursor").value_or("")));
      }
      auto id = id_of(rt.param);
      if (auto* r = std::get_if<HttpResponse>(&id)) return std::move(*r);
      if (method == "PATCH") {
        auto body = parse_object_body(req);
        if (auto* r = std::get_if<HttpResponse>(&body)) return std::move(*r);
        return json_response(200, registers.update(reg, std::get<std::int64_t>(id), std::get<json>(body), who.name));
      }
      return json_response(200, registers.get(reg, std::get<std::int64_t>(id)));
    }
    case Route::ws: {
      auto r = problem(426, "Upgrade Required",
                       "/api/v1/ws is the WebSocket endpoint; connect with a WebSocket client (Upgrade: websocket)",
                       "", path);
      r.set_header("Upgrade", "websocket");
      return r;
    }
    default: break;
  }
  return problem(404, "Not Found", "no such API route: '" + std::string(path) + "'", "", path);
}

HttpResponse Router::create_job(const HttpRequest& req, const Principal& who, std::string_view path) {
  auto body = parse_object_body(req);
  if (auto* r = std::get_if<HttpResponse>(&body)) return std::move(*r);
  const json& j = std::get<json>(body);

  auto run = [&] {
    auto created = jobs_.create(j, who.name);
    auto r = json_response(201, created);
    if (const auto id = created.find("id"); id != created.end() && id->is_number_integer())
      r.set_header("Location", std::string(kApiPrefix) + "/jobs/" + std::to_string(id->get<std::int64_t>()));
    return r;
  };

  const auto key_header = req.header("Idempotency-Key");
  if (!key_header) return run();
  const std::string key(trim(*key_header));
  if (key.empty() || key.size() > 200)
    return problem(400, "Bad Request", "the Idempotency-Key header must be 1–200 characters", "Idempotency-Key",
                   path);

  // Object keys are sorted: the same JSON is the same text, whatever its order and spacing.
  const std::string request = req.method + " " + std::string(path) + "\n" + api::to_text(j);
  return idem_->once(who, key, request, path, [&] {
    HttpResponse r;
    try {
      r = run();
    } catch (const jobs::Refusal& e) {
      r = refused(e, path);
    }
    r.set_header("Cache-Control", "no-store");
    r.set_header("X-Content-Type-Options", "nosniff");
    return r;
  });
}

HttpResponse Router::serve_static(const HttpRequest& req, std::string_view raw_path) {
  if (req.method != "GET" && req.method != "HEAD") {
    auto r = problem(405, "Method Not Allowed", req.method + " is not allowed on static files; allowed: GET, HEAD");
    r.set_header("Allow", "GET, HEAD");
    return r;
  }
  const auto decoded = percent_decode(raw_path);
  if (!decoded || decoded->empty() || decoded->front() != '/')
    return problem(400, "Bad Request", "the path has a malformed percent-escape or does not start with '/'");
  const auto segments = split(std::string_view(*decoded).substr(1), '/');
  for (auto s : segments)
    if (s == ".." || s.find('\\') != std::string_view::npos)
      return problem(400, "Bad Request", "the path must not contain '..' or '\\' segments");
  const std::string_view last = segments.back();
  const bool looks_like_file = last.find('.') != std::string_view::npos;

  std::error_code ec;
  if (config_.web_root.empty() || !fs::is_directory(config_.web_root, ec)) {
    if (!looks_like_file) return web_ui_not_built(config_.web_root);
    return problem(404, "Not Found", "the web UI is not built, so there is no '" + *decoded + "'");
  }

  const fs::path root = fs::weakly_canonical(config_.web_root, ec);
  fs::path file = root / fs::path(decoded->substr(1));
  if (fs::is_directory(file, ec)) file /= "index.html";
  if (!fs::is_regular_file(file, ec)) {
    if (looks_like_file) return problem(404, "Not Found", "no file '" + *decoded + "' in the web UI");
    file = root / "index.html";  // SPA fallback: the client-side router owns the path
  }
  // Symlinks inside the web root must not lead out of it.
  const fs::path real = fs::weakly_canonical(file, ec);
  const auto rel = real.lexically_relative(root);
  if (ec || rel.empty() || *rel.begin() == "..")
    return problem(404, "Not Found", "no file '" + *decoded + "' in the web UI");

  std::ifstream in(real, std::ios::binary);
  if (!in) {
    if (real.filename() == "index.html") return web_ui_not_built(config_.web_root);
    return problem(404, "Not Found", "no file '" + *decoded + "' in the web UI");
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  HttpResponse r;
  r.body = std::move(ss).str();
  r.set_header("Content-Type", mime_type(real));
  if (real.filename() == "index.html")
    r.set_header("Cache-Control", "no-cache");
  else if (decoded->starts_with("/assets/"))
    r.set_header("Cache-Control", "public, max-age=31536000, immutable");  // Vite's content-hashed names
  else
    r.set_header("Cache-Control", "no-cache");
  if (r.header("Content-Type")->starts_with("text/html")) r.set_header("X-Frame-Options", "DENY");
  return r;
}

}  // namespace navcal::server
