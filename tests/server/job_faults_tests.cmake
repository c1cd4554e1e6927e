# Job steps under every device fault: the step fails naming the device and the
# fault, the table is at rest within 1 s, no recorded sample is lost.
target_sources(navcal_server_jobs_tests PRIVATE ${CMAKE_CURRENT_LIST_DIR}/test_job_faults.cpp)
