# libFuzzer targets for the record-format framers and parsers, the CALTT-3
# register decoding and the terminal byte stream (configure with
# `cmake --preset fuzz`, run with deploy/fuzz.sh). clang only: the libraries are
# compiled with -fsanitize=fuzzer-no-link,address,undefined (the preset), the
# targets link libFuzzer's main with -fsanitize=fuzzer,address,undefined.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "NAVCAL_BUILD_FUZZ needs clang (libFuzzer); use `cmake --preset fuzz`")
endif()

set(NAVCAL_FUZZ_TARGETS
  gtimu          # LineFramer (both modes, any chunking) + parse_gtimu
  nmea0183       # GGA/RMC/VTG/HDT/GST/ZDA + GPFPD, and the epoch assembler
  novatel        # check_novatel + INSPVA/INSPVAX/RAWIMU/CORRIMUDATA
  sbg_text       # SbgTextParser
  navcal_csv     # NavcalCsvParser (+ write/read of accepted rows)
  record_reader  # read_record(Format::Auto) vs the streaming RecordReader
  turntable_record  # parse_turntable_record
  caltt3         # decode_f32/i32/u32 in every word order
  terminal_stream   # detail::TerminalStream::push_bytes and counters
  gsim_imu_frame    # GsimImuFrameDecoder (the simulator's binary IMU frame)
  flat_json         # read_flat_json_object against the full JSON reader
)

add_custom_target(navcal_fuzz)
foreach(name IN LISTS NAVCAL_FUZZ_TARGETS)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  if(name STREQUAL "caltt3" OR name STREQUAL "terminal_stream")
    # Device-protocol code of navcal::drivers; its internal headers (terminal_stream.hpp) are usable from here.
    target_link_libraries(fuzz_${name} PRIVATE navcal::drivers)
    target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR}/drivers/src)
  else()
    # The record formats alone: no sockets, no libmodbus.
    target_link_libraries(fuzz_${name} PRIVATE navcal::formats)
  endif()
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
                                              -fno-omit-frame-pointer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(navcal_fuzz fuzz_${name})
endforeach()
