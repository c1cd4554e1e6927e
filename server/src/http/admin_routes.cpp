#include "admin_routes.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>

#include "navcal/api/json_mapping.hpp"
#include "navcal/server/webhooks/protocol.hpp"
#include "request_helpers.hpp"

namespace navcal::server {

using nlohmann::json;
using namespace rest;

namespace {

constexpr std::string_view kAdminPrefix = "/api/v1/admin/";
constexpr std::size_t kMaxTokenName = 200;
constexpr std::size_t kMaxDescription = 500;

HttpResponse bad_request(std::string_view detail, std::string_view field, std::string_view path) {
  return Router::problem(400, "Bad Request", detail, field, path);
}

/// What a body may hold: each field's JSON type, and whether it must be there.
struct FieldRule {
  std::string_view name;
  json::value_t type;  ///< string or array
  bool required;
};

/// Refuses unknown fields, missing required ones and wrong types, naming the field as a JSON pointer.
std::optional<HttpResponse> check_fields(const json& body, std::initializer_list<FieldRule> rules,
                                         std::string_view path) {
  std::string allowed;
  for (const auto& r : rules) allowed += (allowed.empty() ? "" : ", ") + std::string(r.name);
  for (auto it = body.begin(); it != body.end(); ++it) {
    const auto rule = std::find_if(rules.begin(), rules.end(), [&](const FieldRule& r) { return r.name == it.key(); });
    if (rule == rules.end())
      return bad_request("unknown field '" + it.key() + "' (allowed here: " + allowed + ")", "/" + it.key(), path);
    if (it->type() != rule->type)
      return bad_request("'" + it.key() + "' must be " +
                             (rule->type == json::value_t::array ? "an array" : "a string") + ", got " + it->type_name(),
                         "/" + it.key(), path);
  }
  for (const auto& r : rules)
    if (r.required && !body.contains(r.name))
      return bad_request("'" + std::string(r.name) + "' is required", "/" + std::string(r.name), path);
  return std::nullopt;
}

/// Runs a validator that throws std::invalid_argument; its message becomes a 400 on `field`.
template <class F>
std::optional<HttpResponse> validated(F&& check, std::string_view field, std::string_view path) {
  try {
    check();
    return std::nullopt;
  } catch (const std::invalid_argument& e) {
    return bad_request(e.what(), field, path);
  }
}

HttpResponse not_found(std::string_view what, std::int64_t id, std::string_view path) {
  return Router::problem(404, "Not Found", "no " + std::string(what) + " " + std::to_string(id), "id", path);
}

HttpResponse conflict(std::string_view detail, std::string_view path) {
  return Router::problem(409, "Conflict", detail, "", path);
}

json user_json(const UserInfo& u) {
  return {{"id", u.id},           {"username", u.username},
          {"role", u.role},       {"created_at", api::iso8601_or_null(u.created_at_ms)},
          {"revoked", u.revoked}, {"revoked_at", api::iso8601_or_null(u.revoked_at_ms)}};
}

json token_json(const TokenInfo& t) {
  return {{"id", t.id},           {"name", t.name},
          {"role", t.role},       {"created_at", api::iso8601_or_null(t.created_at_ms)},
          {"revoked", t.revoked}, {"revoked_at", api::iso8601_or_null(t.revoked_at_ms)}};
}

json webhook_json(const db::WebhookRow& w) {
  return {{"id", w.id},
          {"url", w.url},
          {"description", w.description},
          {"events", w.events},
          {"created_by", w.created_by},
          {"created_at", api::iso8601_or_null(w.created_at_ms)},
          {"revoked", w.revoked},
          {"revoked_at", api::iso8601_or_null(w.revoked_at_ms)}};
}

json attempt_json(const db::WebhookAttemptRow& a) {
  return {{"id", a.id},
          {"delivery_id", a.delivery_id},
          {"event_id", a.event_id},
          {"event_type", a.event_type},
          {"attempt", a.attempt},
          {"attempted_at", api::iso8601_or_null(a.attempted_at_ms)},
          {"outcome", a.error.empty() ? "delivered" : "failed"},
          {"http_status", a.http_status > 0 ? json(a.http_status) : json(nullptr)},
          {"error", a.error.empty() ? json(nullptr) : json(a.error)},
          {"duration_ms", a.duration_ms},
          {"next_attempt_at", api::iso8601_or_null(a.next_attempt_at_ms)}};
}

/// One page of a listing: `fetch(limit + 1, before_id)` gives the rows, `to_json` maps one.
template <class Fetch, class ToJson>
HttpResponse page(std::string_view name, std::string_view query, std::string_view path, Fetch fetch, ToJson to_json) {
  const auto limit = parse_limit(query, path);
  if (const auto* r = std::get_if<HttpResponse>(&limit)) return *r;
  const auto cursor = parse_cursor(query, path);
  if (const auto* r = std::get_if<HttpResponse>(&cursor)) return *r;
  const int n = std::get<int>(limit);
  json items = json::array();
  for (const auto& row : fetch(n + 1, std::get<std::int64_t>(cursor))) items.push_back(to_json(row));
  return json_response(200, page_json(name, std::move(items), n));
}

std::optional<std::string> string_field(const json& body, std::string_view name) {
  const auto it = body.find(name);
  if (it == body.end()) return std::nullopt;
  return it->get<std::string>();
}

}  // namespace

const std::array<AdminRoutes::Route, 10> AdminRoutes::kRoutes = {{
    {"POST", "users", &AdminRoutes::create_user},
    {"GET", "users", &AdminRoutes::list_users},
    {"POST", "users/{id}/revoke", &AdminRoutes::revoke_user},
    {"POST", "tokens", &AdminRoutes::create_token},
    {"GET", "tokens", &AdminRoutes::list_tokens},
    {"POST", "tokens/{id}/revoke", &AdminRoutes::revoke_token},
    {"POST", "webhooks", &AdminRoutes::create_webhook},
    {"GET", "webhooks", &AdminRoutes::list_webhooks},
    {"POST", "webhooks/{id}/revoke", &AdminRoutes::revoke_webhook},
    {"GET", "webhooks/{id}/deliveries", &AdminRoutes::list_deliveries},
}};

AdminRoutes::AdminRoutes(std::shared_ptr<db::Database> db, Auth& auth)
    : auth_(auth), webhooks_(db), audit_(std::move(db)) {}

HttpResponse AdminRoutes::handle(const HttpRequest& req, std::string_view path, std::string_view query,
                                 const Authenticate& authenticate) {
  const auto seg = split(path.starts_with(kAdminPrefix) ? path.substr(kAdminPrefix.size()) : std::string_view{}, '/');
  const std::string method = req.method == "HEAD" ? std::string("GET") : req.method;
  const Route* route = nullptr;
  std::string allow;
  std::string_view id_text;
  for (const auto& r : kRoutes) {
    const auto pat = split(r.pattern, '/');
    if (pat.size() != seg.size()) continue;
    bool match = true;
    std::string_view param;
    for (std::size_t i = 0; i < pat.size() && match; ++i) {
      if (pat[i] == "{id}") param = seg[i];
      match = pat[i] == "{id}" ? !seg[i].empty() : pat[i] == seg[i];
    }
    if (!match) continue;
    allow += (allow.empty() ? "" : ", ") + std::string(r.method == "GET" ? "GET, HEAD" : r.method);
    if (r.method == method) {
      route = &r;
      id_text = param;
    }
  }
  if (allow.empty())
    return Router::problem(404, "Not Found",
                           "no such admin route: '" + std::string(path) +
                               "'; the routes are listed in /api/v1/openapi.yaml",
                           "", path);
  if (!route) {
    auto r = Router::problem(405, "Method Not Allowed",
                             req.method + " is not allowed on " + std::string(path) + "; allowed: " + allow, "", path);
    r.set_header("Allow", allow);
    return r;
  }

  auto who_or = authenticate();
  if (auto* r = std::get_if<HttpResponse>(&who_or)) return std::move(*r);
  const Principal& who = std::get<Principal>(who_or);
  if (!Auth::role_at_least(who.role, "admin"))
    return Router::problem(403, "Forbidden", "this needs the role admin; '" + who.name + "' is " + who.role, "", path);

  std::int64_t id = 0;
  if (!id_text.empty()) {
    auto parsed = parse_id(id_text, "id");
    if (auto* r = std::get_if<HttpResponse>(&parsed)) return std::move(*r);
    id = std::get<std::int64_t>(parsed);
  }
  return (this->*(route->handler))(Call{req, who, path, query, id});
}

void AdminRoutes::record(const std::string& actor, const std::string& action, const std::string& detail) noexcept {
  try {
    audit_.append(actor, action, detail);
  } catch (const std::exception& e) {
    spdlog::error("audit log: could not record {} by {} ({}): {}", action, actor, detail, e.what());
  }
}

// ---- users ------------------------------------------------------------------------------

HttpResponse AdminRoutes::create_user(const Call& c) {
  auto parsed = parse_object_body(c.req);
  if (auto* r = std::get_if<HttpResponse>(&parsed)) return std::move(*r);
  const json& b = std::get<json>(parsed);
  if (auto bad = check_fields(b,
                              {{"username", json::value_t::string, true},
                               {"password", json::value_t::string, true},
                               {"role", json::value_t::string, true}},
                              c.path))
    return std::move(*bad);
  const auto username = b["username"].get<std::string>();
  const auto password = b["password"].get<std::string>();
  const auto role = b["role"].get<std::string>();
  if (auto bad = validated([&] { Auth::validate_username(username); }, "/username", c.path)) return std::move(*bad);
  if (auto bad = validated([&] { Auth::validate_password(username, password); }, "/password", c.path))
    return std::move(*bad);
  if (auto bad = validated([&] { Auth::validate_role(role); }, "/role", c.path)) return std::move(*bad);
  std::int64_t id = 0;
  try {
    id = auth_.create_user(username, password, role, c.who.name);  // audited there
  } catch (const std::invalid_argument& e) {
    // Every field was checked above: what is left is a username already taken.
    return Router::problem(409, "Conflict", e.what(), "/username", c.path);
  }
  return json_response(201, user_json(*auth_.user(id)));
}

HttpResponse AdminRoutes::list_users(const Call& c) {
  return page("users", c.query, c.path, [&](int n, std::int64_t before) { return auth_.list_users(n, before); },
              user_json);
}

HttpResponse AdminRoutes::revoke_user(const Call& c) {
  const auto user = auth_.user(c.id);
  const std::string name = user ? "user '" + user->username + "'" : "user " + std::to_string(c.id);
  switch (auth_.revoke_user(c.id, c.who)) {  // audited there
    case Revocation::revoked: break;
    case Revocation::not_found: return not_found("user", c.id, c.path);
    case Revocation::already_revoked: return conflict(name + " is already revoked", c.path);
    case Revocation::last_admin:
      return conflict(name + " is the last admin who is not revoked; create another admin before revoking this one",
                      c.path);
    case Revocation::self:
      return conflict("you cannot revoke yourself; another admin can", c.path);
  }
  return json_response(200, user_json(*auth_.user(c.id)));
}

// ---- tokens -------------------------------------------------------------------------------

HttpResponse AdminRoutes::create_token(const Call& c) {
  auto parsed = parse_object_body(c.req);
  if (auto* r = std::get_if<HttpResponse>(&parsed)) return std::move(*r);
  const json& b = std::get<json>(parsed);
  if (auto bad = check_fields(b, {{"name", json::value_t::string, true}, {"role", json::value_t::string, true}},
                              c.path))
    return std::move(*bad);
  const auto name = b["name"].get<std::string>();
  const auto role = b["role"].get<std::string>();
  if (name.empty() || name.size() > kMaxTokenName)
    return bad_request("'name' must have 1–" + std::to_string(kMaxTokenName) +
                           " characters (who or what uses the token, e.g. \"lims\")",
                       "/name", c.path);
  if (auto bad = validated([&] { Auth::validate_role(role); }, "/role", c.path)) return std::move(*bad);
  const IssuedToken issued = auth_.issue_token(name, role, c.who.name);  // audited there
  json out = token_json(issued.info);
  out["secret"] = issued.token;
  return json_response(201, out);
}

HttpResponse AdminRoutes::list_tokens(const Call& c) {
  return page("tokens", c.query, c.path, [&](int n, std::int64_t before) { return auth_.list_tokens(n, before); },
              token_json);
}

HttpResponse AdminRoutes::revoke_token(const Call& c) {
  switch (auth_.revoke_token(c.id, c.who.name)) {  // audited there
    case Revocation::revoked: break;
    case Revocation::not_found: return not_found("token", c.id, c.path);
    case Revocation::already_revoked:
      return conflict("token " + std::to_string(c.id) + " is already revoked", c.path);
    case Revocation::last_admin:
    case Revocation::self: break;  // not refused for tokens
  }
  return json_response(200, token_json(*auth_.token(c.id)));
}

// ---- webhooks ---------------------------------------------------------------------------------

HttpResponse AdminRoutes::create_webhook(const Call& c) {
  auto parsed = parse_object_body(c.req);
  if (auto* r = std::get_if<HttpResponse>(&parsed)) return std::move(*r);
  const json& b = std::get<json>(parsed);
  if (auto bad = check_fields(b,
                              {{"url", json::value_t::string, true},
                               {"description", json::value_t::string, false},
                               {"events", json::value_t::array, false}},
                              c.path))
    return std::move(*bad);
  db::WebhookRow w;
  w.url = b["url"].get<std::string>();
  const auto url = webhooks::parse_http_url(w.url);
  if (const auto* why = std::get_if<std::string>(&url))
    return bad_request("'url' cannot receive webhooks: " + *why, "/url", c.path);
  w.description = string_field(b, "description").value_or("");
  if (w.description.size() > kMaxDescription)
    return bad_request("'description' must have at most " + std::to_string(kMaxDescription) + " characters",
                       "/description", c.path);
  const auto known = webhooks::event_types();
  std::string known_list;
  for (const auto t : known) known_list += (known_list.empty() ? "" : ", ") + std::string(t);
  if (const auto events = b.find("events"); events != b.end()) {
    if (events->empty())
      return bad_request("'events' must name at least one event type (" + known_list + "), or be left out for all",
                         "/events", c.path);
    std::set<std::string> seen;
    for (std::size_t i = 0; i < events->size(); ++i) {
      const json& e = (*events)[i];
      const std::string field = "/events/" + std::to_string(i);
      if (!e.is_string()) return bad_request("each event type must be a string, got " + std::string(e.type_name()), field, c.path);
      const auto type = e.get<std::string>();
      if (std::find(known.begin(), known.end(), type) == known.end())
        return bad_request("unknown event type '" + type + "' (known: " + known_list + ")", field, c.path);
      if (!seen.insert(type).second) return bad_request("event type '" + type + "' is named twice", field, c.path);
      w.events.push_back(type);
    }
  } else {
    for (const auto t : known) w.events.emplace_back(t);
  }
  w.secret = webhooks::new_secret();
  w.created_by = c.who.name;
  const db::WebhookRow stored = webhooks_.add(w);
  record(c.who.name, "webhook.create", "webhook " + std::to_string(stored.id) + " " + stored.url);
  json out = webhook_json(stored);
  out["secret"] = stored.secret;
  return json_response(201, out);
}

HttpResponse AdminRoutes::list_webhooks(const Call& c) {
  return page("webhooks", c.query, c.path, [&](int n, std::int64_t before) { return webhooks_.list(n, before); },
              webhook_json);
}

HttpResponse AdminRoutes::revoke_webhook(const Call& c) {
  switch (webhooks_.revoke(c.id)) {
    case db::WebhookRepository::Revocation::revoked: break;
    case db::WebhookRepository::Revocation::not_found: return not_found("webhook", c.id, c.path);
    case db::WebhookRepository::Revocation::already_revoked:
      return conflict("webhook " + std::to_string(c.id) + " is already revoked", c.path);
  }
  const auto w = webhooks_.get(c.id);
  record(c.who.name, "webhook.revoke", "webhook " + std::to_string(c.id) + " " + w->url + " (pending deliveries cancelled)");
  return json_response(200, webhook_json(*w));
}

HttpResponse AdminRoutes::list_deliveries(const Call& c) {
  if (!webhooks_.get(c.id)) return not_found("webhook", c.id, c.path);
  return page("deliveries", c.query, c.path,
              [&](int n, std::int64_t before) { return webhooks_.attempts(c.id, n, before); }, attempt_json);
}

}  // namespace navcal::server
