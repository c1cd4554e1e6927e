# navcal::emulators: the virtual rate table (a libmodbus CALTT-3 server), the
# virtual GNSS/INS simulator (GSIM/1), the virtual terminal (its IMU error
# model, GNSS/INS filter, output streams and SDK control server) and the virtual
# station that runs them on one clock. Separate implementations of the same wire
# protocols as hardware; the drivers never know they talk to one. Only the
# program's entry point (app/) and the tests link this.
add_library(navcal_emulators
  src/turntable_emulator.cpp
  src/gsim_emulator.cpp
  src/virtual_terminal.cpp
  src/resting_plate.cpp
  src/terminal_navigator.cpp
  src/terminal_sdk.cpp
  src/environment_emulator.cpp
  src/virtual_station.cpp
)
add_library(navcal::emulators ALIAS navcal_emulators)
target_include_directories(navcal_emulators PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_emulators
  PUBLIC navcal::core navcal::formats navcal::drivers
  PRIVATE PkgConfig::modbus Boost::headers Threads::Threads)
