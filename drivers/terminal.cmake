# The terminal side of navcal::drivers: $GTIMU format, TCP terminal link, virtual terminal.
target_sources(navcal_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/nmea.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/tcp_terminal_link.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/emulators/virtual_terminal.cpp
)
