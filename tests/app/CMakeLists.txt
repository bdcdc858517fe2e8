# The operator's control channel to a running cell (a Unix socket in a temp folder; no network).
cell_add_test(test_control_channel
  SOURCES test_control_channel.cpp ../recipes/recipe_fixture.cpp
  LIBS cell_app recipes opencv_imgcodecs opencv_imgproc
  LABELS unit)
target_include_directories(test_control_channel PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../recipes)
# GCC 12 reports false -Wrestrict on std::string assignment/concatenation at -O2 (GCC bug 105651).
target_compile_options(test_control_channel PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
