add_library(navcal_drivers INTERFACE)
add_library(navcal::drivers ALIAS navcal_drivers)
target_include_directories(navcal_drivers INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_drivers INTERFACE navcal::core)
