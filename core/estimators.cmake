# Turntable estimators (SPEC §7.2.2–7.2.4, accelerometer six-position / 12-parameter)
# and the analysis of a turntable raw record.
target_sources(navcal_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/turntable_estimators.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/turntable_analysis.cpp
)
