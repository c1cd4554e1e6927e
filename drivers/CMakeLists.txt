add_library(navcal_drivers src/caltt3.cpp src/emulators/virtual_station.cpp)
add_library(navcal::drivers ALIAS navcal_drivers)
target_include_directories(navcal_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_drivers
  PUBLIC navcal::core
  PRIVATE PkgConfig::modbus Boost::headers Threads::Threads nlohmann_json::nlohmann_json)
# Sources of the turntable side and of the terminal side.
include(turntable.cmake OPTIONAL)
include(terminal.cmake OPTIONAL)
# Record formats (parsers and framers, no sockets).
include(formats.cmake OPTIONAL)
include(turntable_record.cmake OPTIONAL)
include(links.cmake OPTIONAL)
# The GNSS/INS joint simulator: NavSimulator, the GSIM/1 driver and emulator, its IMU frame.
include(simulator.cmake OPTIONAL)
# The virtual terminal's navigation side (filter output, SDK control server).
include(virtual_terminal_nav.cmake OPTIONAL)
# The terminal's SDK control link (driver side).
include(terminal_control.cmake OPTIONAL)
