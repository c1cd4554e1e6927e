# The GNSS/INS joint simulator: NavSimulator's GSIM/1 driver, the GSIM/1
# emulator (virtual simulator) and its binary IMU frame.
target_sources(navcal_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/gsim_simulator.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/emulators/gsim_emulator.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/gsim_imu_frame.cpp
)
