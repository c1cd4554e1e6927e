#pragma once
// Calling Router::handle in the route tests: requests, headers, JSON and
// problem+json answers, session cookies.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "navcal/server/routes.hpp"

namespace navcal::httptest {

using Headers = std::vector<std::pair<std::string, std::string>>;

inline server::HttpRequest request(std::string method, std::string target, Headers headers = {},
                                   std::string body = {}) {
  server::HttpRequest r;
  r.method = std::move(method);
  r.target = std::move(target);
  r.headers = std::move(headers);
  r.body = std::move(body);
  return r;
}

inline std::string header_or_empty(const server::HttpResponse& r, std::string_view name) {
  const auto h = r.header(name);
  return h ? std::string(*h) : std::string();
}

inline nlohmann::json body_of(const server::HttpResponse& r) {
  nlohmann::json j = nlohmann::json::parse(r.body, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << r.body;
  return j;
}

/// Checks a problem+json response (and its field, when given); returns its body.
inline nlohmann::json expect_problem(const server::HttpResponse& r, int status, const std::string& field = {}) {
  EXPECT_EQ(r.status, status) << r.body;
  EXPECT_EQ(header_or_empty(r, "Content-Type"), "application/problem+json") << r.body;
  nlohmann::json j = body_of(r);
  EXPECT_EQ(j.value("status", 0), status) << r.body;
  EXPECT_TRUE(j.contains("title")) << r.body;
  EXPECT_TRUE(j["detail"].is_string()) << r.body;
  if (!field.empty()) {
    EXPECT_EQ(j.value("field", std::string()), field) << r.body;
  }
  return j;
}

/// The value of `name=` in a Set-Cookie header, "" when absent.
inline std::string cookie_value(const std::string& set_cookie, const std::string& name) {
  const auto p = set_cookie.find(name + "=");
  if (p != 0) return {};
  const auto start = name.size() + 1;
  return set_cookie.substr(start, set_cookie.find(';') - start);
}

}  // namespace navcal::httptest
