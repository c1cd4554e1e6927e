# The driver side of the terminal's SDK control link ($NCSDK over TCP, POSIX
# sockets): IMU selection, output format and rate, status, navigation reset.
target_sources(navcal_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/terminal_control.cpp
)
