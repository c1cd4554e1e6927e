#include "navcal/server/version.hpp"

namespace navcal::server {
std::string_view version() { return NAVCAL_VERSION; }
}  // namespace navcal::server
