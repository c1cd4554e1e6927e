add_library(navcal_db INTERFACE)
add_library(navcal::db ALIAS navcal_db)
target_include_directories(navcal_db INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_db INTERFACE navcal::core)
