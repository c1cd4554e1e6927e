# The HTTP/WebSocket side of navcal::server: routes, auth, the WebSocket protocol and
# the Beast sessions (with the webhooks' HTTP client, the only translation units that include Beast).
target_sources(navcal_server PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/http/auth.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/http/routes.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/http/request_helpers.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/http/idempotency.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/http/admin_routes.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/http/ws_protocol.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/http/server.cpp
)
