# Tests: doctest, one executable per area, registered with CTest.
# Labels: unit (no network), integration (real loopback peers), hardware (skips without hardware),
# e2e (simulated line), no_sanitize (too slow or meaningless under ASan).
add_library(cell_doctest_main STATIC doctest_main.cpp)
target_link_libraries(cell_doctest_main PUBLIC doctest::doctest)

# cell_add_test(NAME SOURCES ... LIBS ... [LABELS ...])
function(cell_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  # A sanitizer tree never runs a no_sanitize test (scripts/test.sh passes -LE no_sanitize), so it
  # does not spend build minutes on one either.
  if((CELL_SANITIZE OR CELL_TSAN) AND "no_sanitize" IN_LIST T_LABELS)
    return()
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE cell_doctest_main ${T_LIBS})
  # Headers shared by tests of several areas: "support/....hpp".
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE CELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CELL_BINARY_DIR="${PROJECT_BINARY_DIR}")
  cell_target_defaults(${name})
  add_test(NAME ${name} COMMAND ${name})
  if(T_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}")
  endif()
endfunction()

# Each area keeps its own CMakeLists.txt, so areas are added without editing this file.
foreach(area unit vision tracking sim camera plc_io recipes calibration app e2e fuzz hmi mqtt install)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
