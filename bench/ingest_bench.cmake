# Raw-sample ingest into SQLite: the record store against plain prepared inserts.
target_sources(navcal_bench PRIVATE ${CMAKE_CURRENT_LIST_DIR}/bench_ingest.cpp)
target_link_libraries(navcal_bench PRIVATE navcal::db SQLite::SQLite3)
