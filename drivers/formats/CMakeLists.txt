# navcal::formats: the record formats (NMEA 0183 and $GPFPD/$GTIMU, NovAtel
# ASCII, sbgCenter text export, navcal CSV, the turntable raw record, the
# simulator's binary IMU frame), the record reader over them, the scenario and
# error-model JSON, the bounded JSON reader, and the fast column reader of CSV
# files (split over the threads the caller passes). Parsers and writers only: no
# sockets, no devices, so `navcal analyze` and the fuzzers need nothing else.
add_library(navcal_formats
  src/time_tags.cpp
  src/nmea.cpp
  src/nmea0183.cpp
  src/novatel.cpp
  src/sbg_text.cpp
  src/navcal_csv.cpp
  src/record_reader.cpp
  src/csv_columns.cpp
  src/turntable_record.cpp
  src/gsim_imu_frame.cpp
  src/scenario_json.cpp
  src/json_text.cpp
  src/flat_json.cpp
)
add_library(navcal::formats ALIAS navcal_formats)
target_include_directories(navcal_formats PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_formats PUBLIC navcal::core nlohmann_json::nlohmann_json PRIVATE Threads::Threads)
