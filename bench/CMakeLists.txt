# Benchmarks print JSON figures next to a baseline measured in the same run; they never pass/fail
# on time. Each area keeps its own CMakeLists.txt.
foreach(area vision plc_io app camera tracking services)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
