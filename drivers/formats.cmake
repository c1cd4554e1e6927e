# Record formats: NMEA 0183 and $GPFPD, NovAtel ASCII, sbgCenter text export,
# navcal CSV, the record reader over them, and the fast column reader of CSV
# files (parsers only: no sockets).
# nmea.cpp (framing, checksum, $GTIMU) is listed by terminal.cmake.
target_sources(navcal_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/time_tags.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/nmea0183.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/novatel.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/sbg_text.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/navcal_csv.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/record_reader.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/csv_columns.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/scenario_json.cpp
)
