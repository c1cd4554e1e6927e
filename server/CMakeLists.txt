add_library(navcal_server INTERFACE)
add_library(navcal::server ALIAS navcal_server)
target_include_directories(navcal_server INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_server INTERFACE navcal::core navcal::drivers navcal::db navcal::api)
