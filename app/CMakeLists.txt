# The navcal executable and the two libraries it is made of besides the
# engine's: the offline commands, which read and write files only (core and
# formats: no sockets, no libmodbus, no database), and the station assembly,
# the one place that builds virtual stations and hands them to the engine.
add_library(navcal_offline STATIC
  src/cli.cpp src/cli_output.cpp src/cmd_analyze.cpp src/cmd_convert.cpp src/cmd_scenario.cpp)
target_include_directories(navcal_offline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(navcal_offline PUBLIC navcal::core navcal::formats nlohmann_json::nlohmann_json Threads::Threads)

add_library(navcal_stations STATIC src/stations.cpp)
add_library(navcal::stations ALIAS navcal_stations)
target_include_directories(navcal_stations PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_stations PUBLIC navcal::server navcal::emulators navcal::drivers nlohmann_json::nlohmann_json)

add_executable(navcal src/main.cpp src/open_db.cpp src/cmd_export.cpp src/cmd_emulate.cpp)
target_link_libraries(navcal PRIVATE navcal_offline navcal::stations navcal::server navcal::emulators navcal::drivers
  navcal::db navcal::core spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(navcal PRIVATE NAVCAL_DEFAULT_WEB_ROOT="${PROJECT_SOURCE_DIR}/web/dist")
