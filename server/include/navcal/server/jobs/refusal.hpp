#pragma once
// Why the engine refuses what it is asked. It knows no HTTP: the edge maps the
// kind to a status (400, 404, 409) and the rest to application/problem+json.
#include <stdexcept>
#include <string>

namespace navcal::server::jobs {

enum class RefusalKind {
  Invalid,   ///< malformed, of the wrong type, out of range, or naming nothing registered
  NotFound,  ///< the job, prompt, stream, station or register entry asked for does not exist
  Conflict,  ///< not in this state: the job has finished, the prompt is answered, the log is uploaded
};

class Refusal : public std::runtime_error {
 public:
  /// `title` a short summary; `detail` what is wrong and what to do next;
  /// `field` the JSON pointer of the offending request field
  /// ("/params/scale_factor/rates_dps/3") or query parameter, or "".
  Refusal(RefusalKind kind, std::string title, const std::string& detail, std::string field = "")
      : std::runtime_error(detail), kind_(kind), title_(std::move(title)), field_(std::move(field)) {}
  RefusalKind kind() const { return kind_; }
  const std::string& title() const { return title_; }
  const std::string& field() const { return field_; }

 private:
  RefusalKind kind_;
  std::string title_;
  std::string field_;
};

}  // namespace navcal::server::jobs
