# HTTP/WebSocket side of navcal::server: auth, routes (Router::handle without sockets),
# the WebSocket protocol functions, and the real Server with Boost.Beast clients.
add_executable(navcal_server_http_tests
  ${CMAKE_CURRENT_LIST_DIR}/test_auth.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_routes.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_admin_routes.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_idempotency.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_ws_protocol.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_http_server.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_road_method.cpp)
target_include_directories(navcal_server_http_tests PRIVATE ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(navcal_server_http_tests PRIVATE
  navcal::stations navcal::server navcal::db navcal::drivers GTest::gtest_main
  Boost::headers Threads::Threads PkgConfig::sodium)
gtest_discover_tests(navcal_server_http_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
