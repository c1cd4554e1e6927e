# Tests of the terminal side of navcal::drivers.
target_sources(navcal_drivers_tests PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/test_nmea.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_terminal_config.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_terminal_link.cpp
)
