add_executable(navcal_core_estimators_tests
  ${CMAKE_CURRENT_LIST_DIR}/test_turntable_estimators.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_turntable_analysis.cpp
)
target_link_libraries(navcal_core_estimators_tests PRIVATE navcal::core GTest::gtest_main)
gtest_discover_tests(navcal_core_estimators_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
