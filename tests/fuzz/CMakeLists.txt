# Fuzzing the Modbus request checker and register map, and the connection handling around them.
# Two harnesses:
#   fuzz_modbus_request: frames from one buffer through the checker, executed on the map.
#   fuzz_modbus_session: a byte stream cut into arbitrary recv() pieces through ModbusSession (the
#     server's per-connection code), compared with a reference that frames it whole.
# - test_fuzz_*_replay: each harness driven by a seeded generator, any compiler (also under the
#   sanitizer suite).
# - test_fuzz_*_short: libFuzzer (clang, ASan + UBSan) for 100k inputs, when clang is present.
# - test_fuzz_*_long (CELL_FUZZ=ON): 1e6 inputs.
#   fuzz_modbus_server: the real server (epoll loop, accept, admission, closes) on loopback, each
#     input sent over many connections cut into segments; replay driver only (each input is real
#     socket traffic). test_fuzz_modbus_server_replay: 3000 inputs; FUZZ_REPLAY_RUNS=1000000 to run
#     the harness by hand for long, or test_fuzz_modbus_server_long (CELL_FUZZ=ON).
set(fuzz_lib_sources
  ${PROJECT_SOURCE_DIR}/plc_io/src/modbus_frame.cpp
  ${PROJECT_SOURCE_DIR}/plc_io/src/modbus_session.cpp
  ${PROJECT_SOURCE_DIR}/plc_io/src/plc_map.cpp
  ${PROJECT_SOURCE_DIR}/plc_io/src/register_words.cpp)

find_program(CELL_CLANGXX NAMES clang++-14 clang++)

foreach(harness modbus_request modbus_session)
  add_executable(fuzz_${harness}_replay fuzz_replay_main.cpp fuzz_${harness}.cpp)
  target_link_libraries(fuzz_${harness}_replay PRIVATE plc_io)
  cell_target_defaults(fuzz_${harness}_replay)
  add_test(NAME test_fuzz_${harness}_replay COMMAND fuzz_${harness}_replay)
  set_tests_properties(test_fuzz_${harness}_replay PROPERTIES LABELS unit)

  # libFuzzer needs clang; build the harness with it directly, whatever compiles the rest.
  if(CELL_CLANGXX)
    set(fuzzer ${CMAKE_CURRENT_BINARY_DIR}/fuzz_${harness})
    set(sources ${fuzz_lib_sources} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${harness}.cpp)
    add_custom_command(OUTPUT ${fuzzer}
      COMMAND ${CELL_CLANGXX} -std=c++20 -O1 -g -fno-omit-frame-pointer
              -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
              -I${PROJECT_SOURCE_DIR}/plc_io/include ${sources} -o ${fuzzer}
      DEPENDS ${sources} ${PROJECT_SOURCE_DIR}/plc_io/include/plc_io/modbus_session.hpp
              ${PROJECT_SOURCE_DIR}/plc_io/include/plc_io/plc_map.hpp
              ${PROJECT_SOURCE_DIR}/plc_io/include/plc_io/modbus_frame.hpp
      COMMENT "libFuzzer harness ${harness} (clang, ASan + UBSan)")
    add_custom_target(fuzz_${harness} ALL DEPENDS ${fuzzer})
    add_test(NAME test_fuzz_${harness}_short COMMAND ${fuzzer} -runs=100000 -seed=1 -max_len=1200)
    set_tests_properties(test_fuzz_${harness}_short PROPERTIES LABELS "fuzz;no_sanitize")
    if(CELL_FUZZ)
      add_test(NAME test_fuzz_${harness}_long COMMAND ${fuzzer} -runs=1000000 -seed=2 -max_len=1200
               -print_final_stats=1)
      set_tests_properties(test_fuzz_${harness}_long PROPERTIES LABELS "fuzz;no_sanitize" TIMEOUT 1800)
    endif()
  endif()
endforeach()

add_executable(fuzz_modbus_server_replay fuzz_replay_main.cpp fuzz_modbus_server.cpp)
target_link_libraries(fuzz_modbus_server_replay PRIVATE plc_io)
target_compile_definitions(fuzz_modbus_server_replay PRIVATE FUZZ_REPLAY_DEFAULT_RUNS=3000)
cell_target_defaults(fuzz_modbus_server_replay)
add_test(NAME test_fuzz_modbus_server_replay COMMAND fuzz_modbus_server_replay)
set_tests_properties(test_fuzz_modbus_server_replay PROPERTIES LABELS "unit;fuzz" TIMEOUT 300)
if(CELL_FUZZ)
  add_test(NAME test_fuzz_modbus_server_long COMMAND fuzz_modbus_server_replay)
  set_tests_properties(test_fuzz_modbus_server_long PROPERTIES LABELS "fuzz;no_sanitize" TIMEOUT 7200
    ENVIRONMENT FUZZ_REPLAY_RUNS=1000000)
endif()
