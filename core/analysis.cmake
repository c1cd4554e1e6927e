# Allan deviation, bias stability and record comparison (formulas 1–9).
target_sources(navcal_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/allan.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/record_compare.cpp
)
