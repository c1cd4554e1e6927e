add_executable(navcal_server_jobs_tests
  ${CMAKE_CURRENT_LIST_DIR}/test_job_request.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_job_state.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_scale_factor_job.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_table_items.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_operator_prompts.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_simulator_items.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_registers.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_environment.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_hardware_stations.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_procedures.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_lagging_link.cpp)
target_link_libraries(navcal_server_jobs_tests PRIVATE navcal::stations navcal::server navcal::drivers navcal::db GTest::gtest_main)
gtest_discover_tests(navcal_server_jobs_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
target_sources(navcal_server_jobs_tests PRIVATE ${CMAKE_CURRENT_LIST_DIR}/test_record_analysis.cpp)
# Job steps under every device fault (tests/server/test_job_faults.cpp).
include(${CMAKE_CURRENT_LIST_DIR}/job_faults_tests.cmake OPTIONAL)
