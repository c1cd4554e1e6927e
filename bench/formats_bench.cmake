# Record-format parsers: MB/s of $GPFPD, navcal CSV (read and write), NMEA and NovAtel.
target_sources(navcal_bench PRIVATE ${CMAKE_CURRENT_LIST_DIR}/bench_formats.cpp)
