add_library(navcal_db
  src/database.cpp
  src/schema.cpp
  src/detail.cpp
  src/jobs.cpp
  src/samples.cpp
  src/results.cpp
  src/prompts.cpp
  src/registers.cpp
  src/auth.cpp
  src/audit.cpp
  src/webhooks.cpp
  src/idempotency.cpp
)
add_library(navcal::db ALIAS navcal_db)
target_include_directories(navcal_db PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_db PUBLIC navcal::core PRIVATE SQLite::SQLite3 PkgConfig::sodium)
