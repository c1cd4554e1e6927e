add_executable(navcal src/main.cpp)
target_link_libraries(navcal PRIVATE navcal::server navcal::drivers navcal::db navcal::core spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(navcal PRIVATE NAVCAL_DEFAULT_WEB_ROOT="${PROJECT_SOURCE_DIR}/web/dist")
