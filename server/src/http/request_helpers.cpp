#include "request_helpers.hpp"

#include <algorithm>
#include <charconv>
#include <cstdint>

#include "navcal/api/json_mapping.hpp"
#include "navcal/drivers/formats/json_text.hpp"

namespace navcal::server::rest {

using nlohmann::json;

namespace {

// Request bodies: the body size is bounded by RouterConfig::max_body_bytes before
// parsing; no route takes a document deeper than a few levels.
constexpr drivers::formats::JsonTextLimits kRequestJsonLimits{.max_depth = 32, .max_bytes = SIZE_MAX};

}  // namespace

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t pos = s.find(sep, start);
    out.push_back(s.substr(start, pos == std::string_view::npos ? std::string_view::npos : pos - start));
    if (pos == std::string_view::npos) break;
    start = pos + 1;
  }
  return out;
}

std::optional<std::string> query_param(std::string_view query, std::string_view name) {
  if (query.empty()) return std::nullopt;
  for (auto pair : split(query, '&')) {
    const auto eq = pair.find('=');
    if (pair.substr(0, eq) != name) continue;
    std::string value(eq == std::string_view::npos ? std::string_view{} : pair.substr(eq + 1));
    std::replace(value.begin(), value.end(), '+', ' ');
    return percent_decode(value).value_or(value);
  }
  return std::nullopt;
}

HttpResponse json_response(int status, const json& body) {
  HttpResponse r;
  r.status = status;
  r.set_header("Content-Type", "application/json");
  r.body = api::to_text(body);
  return r;
}

std::variant<json, HttpResponse> parse_object_body(const HttpRequest& req) {
  if (req.body.empty())
    return Router::problem(400, "Bad Request", "the request body is empty; send a JSON object");
  try {
    json j = drivers::formats::parse_json_text(req.body, kRequestJsonLimits);
    if (!j.is_object())
      return Router::problem(400, "Bad Request",
                             std::string("the request body must be a JSON object, got ") + j.type_name());
    return j;
  } catch (const drivers::formats::JsonTextError& e) {
    return Router::problem(400, "Bad Request", e.what());
  }
}

std::variant<std::int64_t, HttpResponse> parse_id(std::string_view s, std::string_view param) {
  std::int64_t v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc{} || end != s.data() + s.size() || v <= 0 || s.front() == '0')
    return Router::problem(400, "Bad Request",
                           "path parameter '" + std::string(param) + "' must be a positive integer, got '" +
                               std::string(s) + "'",
                           param);
  return v;
}

std::variant<int, HttpResponse> parse_limit(std::string_view query, std::string_view path) {
  int limit = kDefaultPage;
  if (const auto l = query_param(query, "limit")) {
    const auto [end, ec] = std::from_chars(l->data(), l->data() + l->size(), limit);
    if (l->empty() || ec != std::errc{} || end != l->data() + l->size() || limit < 1 || limit > kMaxPage)
      return Router::problem(400, "Bad Request",
                             "query parameter 'limit' must be an integer 1…" + std::to_string(kMaxPage) + ", got '" +
                                 *l + "'",
                             "limit", path);
  }
  return limit;
}

std::variant<std::int64_t, HttpResponse> parse_cursor(std::string_view query, std::string_view path) {
  const auto c = query_param(query, "cursor");
  if (!c) return std::int64_t{0};
  std::int64_t v = 0;
  const auto [end, ec] = std::from_chars(c->data(), c->data() + c->size(), v);
  if (c->empty() || ec != std::errc{} || end != c->data() + c->size() || v <= 0)
    return Router::problem(400, "Bad Request",
                           "query parameter 'cursor' must be a value returned as next_cursor, got '" + *c + "'",
                           "cursor", path);
  return v;
}

json page_json(std::string_view name, json items, int limit) {
  json out = {{std::string(name), json::array()}, {"next_cursor", nullptr}};
  const auto n = static_cast<std::size_t>(limit);
  if (items.size() > n) {
    out["next_cursor"] = std::to_string(items[n - 1]["id"].get<std::int64_t>());
    items.erase(items.begin() + static_cast<std::ptrdiff_t>(n), items.end());
  }
  out[std::string(name)] = std::move(items);
  return out;
}

}  // namespace navcal::server::rest
