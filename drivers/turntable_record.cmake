# Turntable raw record CSV (the `navcal analyze imu` layout) → core::TurntableRow.
target_sources(navcal_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/formats/turntable_record.cpp
)
