# Tests of the terminals' navigation output on every link ($GPFPD, #INSPVAXA)
# and of the SDK control link driver against a fake SDK server (POSIX sockets
# in the tests: no Boost.Asio here).
target_sources(navcal_drivers_tests PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/test_terminal_nav_links.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_terminal_control.cpp
)
