# Webhooks of navcal::server: the Standard Webhooks signature and URLs, and the
# dispatcher delivering to a real HTTP receiver on loopback (webhook_receiver.hpp).
add_executable(navcal_server_webhook_tests
  ${CMAKE_CURRENT_LIST_DIR}/test_webhook_protocol.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_webhook_dispatcher.cpp)
target_include_directories(navcal_server_webhook_tests PRIVATE ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(navcal_server_webhook_tests PRIVATE
  navcal::stations navcal::server navcal::db navcal::drivers GTest::gtest_main
  Boost::headers Threads::Threads PkgConfig::sodium)
gtest_discover_tests(navcal_server_webhook_tests PROPERTIES LABELS unit TIMEOUT 180 DISCOVERY_TIMEOUT 30)
