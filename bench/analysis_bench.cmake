# Allan deviation of a 1 h, 2 kHz gyro record; comparison of three 1 h runs at 200 Hz.
target_sources(navcal_bench PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/bench_allan.cpp
  ${CMAKE_CURRENT_LIST_DIR}/bench_compare.cpp
)
# bench_compare builds its synthetic records with GeographicLib directly.
target_link_libraries(navcal_bench PRIVATE PkgConfig::GeographicLib)
