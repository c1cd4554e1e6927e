target_sources(navcal_drivers_tests PRIVATE ${CMAKE_CURRENT_LIST_DIR}/test_turntable_record.cpp)
