# Soak tests: a $GTIMU terminal at 2 kHz and a $GPFPD terminal at 200 Hz, each for
# one simulated hour at high virtual speed, through navcal's real link drivers on
# loopback; every sample once and in order, no growth in memory. About a minute
# each in an optimised build (the ci preset); they skip themselves in Debug.
add_executable(navcal_soak_tests ${CMAKE_CURRENT_LIST_DIR}/test_soak.cpp)
target_link_libraries(navcal_soak_tests PRIVATE navcal::emulators navcal::drivers navcal::core GTest::gtest_main Threads::Threads)
gtest_discover_tests(navcal_soak_tests PROPERTIES LABELS system TIMEOUT 900 RUN_SERIAL ON DISCOVERY_TIMEOUT 30)
