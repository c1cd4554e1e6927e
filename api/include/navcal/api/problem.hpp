#pragma once
// RFC 9457 problem details: the body of every error response
// (Content-Type application/problem+json). Schema "Problem" in openapi.yaml.
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace navcal::api {

inline constexpr std::string_view kProblemContentType = "application/problem+json";

struct Problem {
  int status = 500;                ///< HTTP status, 400…599
  std::string title;               ///< short summary; "" → the status's reason phrase
  std::string detail;              ///< what went wrong in this case and what to do next
  std::string field;               ///< JSON pointer or parameter name at fault; "" → omitted
  std::string instance;            ///< the request path; "" → omitted
  std::string type = "about:blank";
};

/// {"type","title","status","detail"[, "field"][, "instance"]}.
/// Throws std::invalid_argument when status is outside 400…599.
nlohmann::json problem_json(const Problem& p);

/// The standard reason phrase of an HTTP status ("Not Found"), "Error" when unknown.
std::string_view reason_phrase(int status);

}  // namespace navcal::api
