#pragma once
// The API description, api/openapi.yaml, compiled into the binary.
#include <string_view>

namespace navcal::api {
/// The bytes of api/openapi.yaml as of the build (served at GET /api/v1/openapi.yaml).
std::string_view openapi_yaml();
}  // namespace navcal::api
