#pragma once
// Cursor pagination of the lists (jobs, registers): newest first, a page of
// `limit` rows, and `next_cursor` the id of the page's last row.
#include <cstdint>
#include <string>

namespace navcal::server::jobs {

/// The row id a page continues before (0: the first page). Throws Refusal Invalid
/// naming `limit` (outside 1…500) or `cursor` (not a value a page returned).
std::int64_t page_start(int limit, const std::string& cursor);

}  // namespace navcal::server::jobs
