#pragma once
// The schema as an ordered list of migrations. A migration, once released, is
// never edited: a change to the schema is a new entry with the next version.
#include <span>
#include <string_view>

namespace navcal::db::detail {

struct Migration {
  int version;
  std::string_view description;
  std::string_view sql;
};

/// Versions 1, 2, … in order, without gaps.
std::span<const Migration> migrations();

}  // namespace navcal::db::detail
