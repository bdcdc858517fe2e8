# Fuzzing the Modbus request checker and the register map.
# - test_fuzz_modbus_replay: the harness driven by a seeded generator, any compiler (also under the
#   sanitizer suite).
# - test_fuzz_modbus_short: libFuzzer (clang, ASan + UBSan) for 100k inputs, when clang is present.
# - test_fuzz_modbus_long (CELL_FUZZ=ON): 1e6 inputs.
set(fuzz_sources
  ${PROJECT_SOURCE_DIR}/plc_io/src/modbus_frame.cpp
  ${PROJECT_SOURCE_DIR}/plc_io/src/plc_map.cpp
  ${PROJECT_SOURCE_DIR}/plc_io/src/register_words.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_modbus_request.cpp)

add_executable(fuzz_modbus_replay fuzz_replay_main.cpp fuzz_modbus_request.cpp)
target_link_libraries(fuzz_modbus_replay PRIVATE plc_io)
cell_target_defaults(fuzz_modbus_replay)
add_test(NAME test_fuzz_modbus_replay COMMAND fuzz_modbus_replay)
set_tests_properties(test_fuzz_modbus_replay PROPERTIES LABELS unit)

# libFuzzer needs clang; build the harness with it directly, whatever compiles the rest.
find_program(CELL_CLANGXX NAMES clang++-14 clang++)
if(CELL_CLANGXX)
  set(fuzzer ${CMAKE_CURRENT_BINARY_DIR}/fuzz_modbus_request)
  add_custom_command(OUTPUT ${fuzzer}
    COMMAND ${CELL_CLANGXX} -std=c++20 -O1 -g -fno-omit-frame-pointer
            -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
            -I${PROJECT_SOURCE_DIR}/plc_io/include ${fuzz_sources} -o ${fuzzer}
    DEPENDS ${fuzz_sources}
    COMMENT "libFuzzer harness (clang, ASan + UBSan)")
  add_custom_target(fuzz_modbus_request ALL DEPENDS ${fuzzer})
  add_test(NAME test_fuzz_modbus_short COMMAND ${fuzzer} -runs=100000 -seed=1 -max_len=600)
  set_tests_properties(test_fuzz_modbus_short PROPERTIES LABELS "fuzz;no_sanitize")
  if(CELL_FUZZ)
    add_test(NAME test_fuzz_modbus_long COMMAND ${fuzzer} -runs=1000000 -seed=2 -max_len=600
             -print_final_stats=1)
    set_tests_properties(test_fuzz_modbus_long PROPERTIES LABELS "fuzz;no_sanitize" TIMEOUT 1800)
  endif()
endif()
