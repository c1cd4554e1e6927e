# cmake -DINPUT=openapi.yaml -DOUTPUT=openapi_yaml.cpp -P embed_openapi.cmake
# Writes a translation unit defining navcal::api::openapi_yaml() over the bytes
# of INPUT (a byte array, so no character in the YAML needs escaping).
if(NOT DEFINED INPUT OR NOT DEFINED OUTPUT)
  message(FATAL_ERROR "embed_openapi.cmake needs -DINPUT=<yaml> and -DOUTPUT=<cpp>")
endif()
file(READ "${INPUT}" hex HEX)
string(LENGTH "${hex}" hex_len)
math(EXPR n_bytes "${hex_len} / 2")
if(n_bytes EQUAL 0)
  message(FATAL_ERROR "${INPUT} is empty; the server would serve no API description")
endif()
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
# Break the initializer into lines of 16 bytes so compilers and diffs stay happy.
string(REGEX REPLACE "((0x[0-9a-f][0-9a-f],){16})" "\\1\n  " bytes "${bytes}")
file(WRITE "${OUTPUT}.tmp"
"// Generated from api/openapi.yaml by api/cmake/embed_openapi.cmake. Do not edit.\n"
"#include \"navcal/api/openapi.hpp\"\n\n"
"namespace navcal::api {\n"
"namespace {\n"
"// unsigned char: bytes above 0x7f (UTF-8) would narrow into a signed char.\n"
"constexpr unsigned char kOpenApiYaml[${n_bytes}] = {\n  ${bytes}\n};\n"
"}  // namespace\n"
"std::string_view openapi_yaml() {\n"
"  return {reinterpret_cast<const char*>(kOpenApiYaml), sizeof kOpenApiYaml};\n"
"}\n"
"}  // namespace navcal::api\n")
file(RENAME "${OUTPUT}.tmp" "${OUTPUT}")
