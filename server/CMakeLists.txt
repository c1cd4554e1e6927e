add_library(navcal_server src/version.cpp)
add_library(navcal::server ALIAS navcal_server)
target_include_directories(navcal_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(navcal_server PRIVATE NAVCAL_VERSION="${PROJECT_VERSION}")
target_link_libraries(navcal_server
  PUBLIC navcal::core navcal::drivers navcal::db navcal::api nlohmann_json::nlohmann_json
  PRIVATE Boost::headers Threads::Threads PkgConfig::sodium spdlog::spdlog)
# HTTP/WebSocket side, the jobs side and the webhooks.
include(http.cmake OPTIONAL)
include(jobs.cmake OPTIONAL)
include(webhooks.cmake)
