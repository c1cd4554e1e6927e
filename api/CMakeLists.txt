add_library(navcal_api INTERFACE)
add_library(navcal::api ALIAS navcal_api)
target_include_directories(navcal_api INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_api INTERFACE navcal::core nlohmann_json::nlohmann_json)
