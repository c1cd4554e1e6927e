# The API's source of truth (openapi.yaml), its problem+json shape and the JSON
# mapping helpers shared by the server and the CLI.

# openapi.yaml is served by the server; it is compiled in as a byte array so
# the binary never depends on the source tree at run time.
set(NAVCAL_OPENAPI_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/openapi_yaml.cpp)
add_custom_command(
  OUTPUT ${NAVCAL_OPENAPI_CPP}
  COMMAND ${CMAKE_COMMAND}
          -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/openapi.yaml
          -DOUTPUT=${NAVCAL_OPENAPI_CPP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_openapi.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/openapi.yaml ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_openapi.cmake
  COMMENT "Embedding api/openapi.yaml"
  VERBATIM)

add_library(navcal_api
  src/problem.cpp
  src/json_mapping.cpp
  ${NAVCAL_OPENAPI_CPP}
)
add_library(navcal::api ALIAS navcal_api)
target_include_directories(navcal_api PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(navcal_api PUBLIC navcal::core nlohmann_json::nlohmann_json)
