add_executable(navcal_system_tests test_serve_scale_factor.cpp test_serve_calibration.cpp test_serve_road.cpp)
# navcal::formats writes the road test's logs.
target_link_libraries(navcal_system_tests PRIVATE navcal::formats GTest::gtest_main Boost::headers nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(navcal_system_tests PRIVATE NAVCAL_BIN="$<TARGET_FILE:navcal>")
add_dependencies(navcal_system_tests navcal)
gtest_discover_tests(navcal_system_tests PROPERTIES LABELS system TIMEOUT 600 RUN_SERIAL ON DISCOVERY_TIMEOUT 30)

# The virtual station's devices through navcal's drivers, analysed by the binary.
add_executable(navcal_station_system_tests test_station_devices.cpp)
target_link_libraries(navcal_station_system_tests PRIVATE navcal::emulators navcal::drivers navcal::core GTest::gtest_main nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(navcal_station_system_tests PRIVATE NAVCAL_BIN="$<TARGET_FILE:navcal>")
add_dependencies(navcal_station_system_tests navcal)
gtest_discover_tests(navcal_station_system_tests PROPERTIES LABELS system TIMEOUT 900 RUN_SERIAL ON DISCOVERY_TIMEOUT 30)

# Soak tests: a terminal streaming for one simulated hour at high virtual speed.
include(soak_tests.cmake OPTIONAL)
