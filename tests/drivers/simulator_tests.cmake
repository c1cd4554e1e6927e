# Tests of the GNSS/INS joint simulator: the GSIM/1 emulator from a raw TCP
# client, the GsimSimulator driver against it, and the binary IMU frame.
target_sources(navcal_drivers_tests PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/test_gsim_imu_frame.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_gsim_emulator.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_gsim_simulator.cpp
)
# test_gsim_emulator.cpp reads the protocol's JSON itself.
target_link_libraries(navcal_drivers_tests PRIVATE nlohmann_json::nlohmann_json)
