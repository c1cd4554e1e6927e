add_executable(navcal_db_tests
  test_database.cpp
  test_jobs.cpp
  test_samples.cpp
  test_results.cpp
  test_auth.cpp
  test_audit.cpp
  test_concurrency.cpp
  test_webhooks.cpp
)
# libsodium directly: the tests recompute record and audit hashes from the
# documented byte layouts, independently of the library's own code.
target_link_libraries(navcal_db_tests PRIVATE navcal::db GTest::gtest_main PkgConfig::sodium Threads::Threads)
# Each test gets its own database directory under here.
target_compile_definitions(navcal_db_tests PRIVATE NAVCAL_DB_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
gtest_discover_tests(navcal_db_tests PROPERTIES LABELS unit TIMEOUT 120 DISCOVERY_TIMEOUT 30)
