# Scenario truth generation with IMU synthesis (target: 1 h at 200 Hz in ≤ 0.3 s).
target_sources(navcal_bench PRIVATE ${CMAKE_CURRENT_LIST_DIR}/bench_scenario.cpp)
