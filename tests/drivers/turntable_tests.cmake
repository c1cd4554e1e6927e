# Tests of the turntable side of navcal::drivers: the CALTT-3 emulator seen from a
# raw libmodbus client, and the ModbusTurntable driver against the emulator.
target_sources(navcal_drivers_tests PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/test_turntable_emulator.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_modbus_turntable.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_virtual_clock.cpp
)
# test_turntable_support.hpp's RawClient speaks libmodbus directly.
target_link_libraries(navcal_drivers_tests PRIVATE PkgConfig::modbus Threads::Threads)
