# CALTT-3 turntable: the libmodbus driver and the virtual table (emulator).
target_sources(navcal_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/modbus_turntable.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/emulators/turntable_emulator.cpp
)
