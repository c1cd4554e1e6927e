#pragma once
// An error a route turns into application/problem+json (RFC 9457).
#include <stdexcept>
#include <string>

namespace navcal::server {

class ApiError : public std::runtime_error {
 public:
  /// `status` HTTP status; `title` short summary; `detail` what to do next;
  /// `field` the JSON pointer of the offending request field ("/params/scale_factor/rates_dps/3"), or "".
  ApiError(int status, std::string title, const std::string& detail, std::string field = "")
      : std::runtime_error(detail), status_(status), title_(std::move(title)), field_(std::move(field)) {}
  int status() const { return status_; }
  const std::string& title() const { return title_; }
  const std::string& field() const { return field_; }

 private:
  int status_;
  std::string title_;
  std::string field_;
};

}  // namespace navcal::server
