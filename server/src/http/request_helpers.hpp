#pragma once
// What the route files share to read requests and write JSON answers: query
// parameters, JSON object bodies within the server's limits, path ids and
// cursor pages. Failures come back as the problem response to send.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "navcal/server/routes.hpp"

namespace navcal::server::rest {

/// Page sizes of every cursor listing (GET /api/v1/jobs, the admin lists).
inline constexpr int kDefaultPage = 50;
inline constexpr int kMaxPage = 500;

std::vector<std::string_view> split(std::string_view s, char sep);

/// The percent-decoded value of `name` in the query string ('+' is a space); nullopt when absent.
std::optional<std::string> query_param(std::string_view query, std::string_view name);

/// 200/201/… with Content-Type application/json.
HttpResponse json_response(int status, const nlohmann::json& body);

/// Parses a JSON object body within the server's JSON limits (depth, size, numbers
/// within a double); the problem says what was wrong and where parsing stopped.
std::variant<nlohmann::json, HttpResponse> parse_object_body(const HttpRequest& req);

/// A path id: a positive integer in int64 (problem field: `param`).
std::variant<std::int64_t, HttpResponse> parse_id(std::string_view s, std::string_view param);

/// `?limit=`: kDefaultPage when absent, else an integer 1…kMaxPage.
std::variant<int, HttpResponse> parse_limit(std::string_view query, std::string_view path);

/// `?cursor=`: 0 when absent (the first page), else the id a page's next_cursor gave.
std::variant<std::int64_t, HttpResponse> parse_cursor(std::string_view query, std::string_view path);

/// {"<name>": items, "next_cursor": the last item's "id" as a string when there is
/// a page after this one, else null}. `items` may hold limit + 1 entries (one
/// more than a page, to know whether another page follows); only `limit` are kept.
nlohmann::json page_json(std::string_view name, nlohmann::json items, int limit);

}  // namespace navcal::server::rest
