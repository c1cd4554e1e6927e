# The virtual terminal's navigation (alignment + GNSS/INS filter) and its SDK
# control protocol; the terminal itself is listed by terminal.cmake.
target_sources(navcal_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/emulators/terminal_navigator.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/emulators/terminal_sdk.cpp
)
