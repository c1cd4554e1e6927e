# The virtual terminal as a GNSS/INS terminal: own IMU model, navigation on the
# external IMU with GNSS, $GPFPD / #INSPVAXA output, the SDK control server.
target_sources(navcal_drivers_tests PRIVATE ${CMAKE_CURRENT_LIST_DIR}/test_virtual_terminal_nav.cpp)
