# Record-format parsers (drivers/formats): their own test executable.
add_executable(navcal_formats_tests
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_time.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_nmea0183.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_novatel.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_text.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_reader.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_json_text.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_flat_json.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_csv_columns.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_formats_csv_round_trip.cpp
)
target_link_libraries(navcal_formats_tests PRIVATE navcal::formats GTest::gtest_main)
gtest_discover_tests(navcal_formats_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
