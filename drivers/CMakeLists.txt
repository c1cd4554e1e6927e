# Three targets, dependencies one way: core ← formats ← drivers ← emulators.
#   navcal::formats    parsers and writers of every record format (no sockets, no devices)
#   navcal::drivers    device interfaces and the real drivers (libmodbus, Boost.Asio)
#   navcal::emulators  the virtual devices, speaking the drivers' wire protocols
add_subdirectory(formats)

add_library(navcal_drivers
  # CALTT-3 turntable: its register map and the libmodbus driver.
  src/caltt3.cpp
  src/modbus_turntable.cpp
  # Terminal links: the stream code they share (framing, parsing, queueing), the
  # TCP client and server, the serial port, the replay of a recorded file.
  src/terminal_stream.cpp
  src/tcp_terminal_link.cpp
  src/serial_terminal_link.cpp
  src/tcp_server_terminal_link.cpp
  src/file_replay_terminal_link.cpp
  # The terminal's SDK control link ($NCSDK over TCP).
  src/terminal_control.cpp
  # The GNSS/INS joint simulator behind NavSimulator: the GSIM/1 driver.
  src/gsim_simulator.cpp
  # The lab's temperature and humidity transmitter on Modbus TCP.
  src/modbus_environment_sensor.cpp
)
add_library(navcal::drivers ALIAS navcal_drivers)
target_include_directories(navcal_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_drivers
  PUBLIC navcal::core navcal::formats
  PRIVATE PkgConfig::modbus Boost::headers Threads::Threads)

add_subdirectory(emulators)
