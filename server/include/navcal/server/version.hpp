#pragma once
#include <string_view>

namespace navcal::server {
/// navcal's version ("0.1.0"), reported by /api/v1/health and stored with results.
std::string_view version();
}  // namespace navcal::server
