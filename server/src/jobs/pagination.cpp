#include "navcal/server/jobs/pagination.hpp"

#include <stdexcept>

#include "navcal/server/jobs/refusal.hpp"

namespace navcal::server::jobs {

std::int64_t page_start(int limit, const std::string& cursor) {
  if (limit < 1 || limit > 500) throw Refusal(RefusalKind::Invalid, "Invalid query", "limit must be within 1…500", "limit");
  if (cursor.empty()) return 0;
  try {
    std::size_t used = 0;
    const std::int64_t before = std::stoll(cursor, &used);
    if (used != cursor.size() || before <= 0) throw std::invalid_argument("cursor");
    return before;
  } catch (const std::exception&) {
    throw Refusal(RefusalKind::Invalid, "Invalid query", "cursor must be a value returned as next_cursor", "cursor");
  }
}

}  // namespace navcal::server::jobs
