add_executable(navcal src/main.cpp src/cli.cpp src/cmd_export.cpp
  src/cmd_scenario.cpp src/cmd_analyze.cpp src/cmd_convert.cpp src/cmd_emulate.cpp src/cli_output.cpp)
target_link_libraries(navcal PRIVATE navcal::server navcal::drivers navcal::db navcal::core spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(navcal PRIVATE NAVCAL_DEFAULT_WEB_ROOT="${PROJECT_SOURCE_DIR}/web/dist")
