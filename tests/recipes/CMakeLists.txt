cell_add_test(test_recipes
  SOURCES test_safe_input.cpp test_recipe_load.cpp test_recipe_corpus.cpp test_recipe_library.cpp
    test_recipe_docs.cpp recipe_fixture.cpp
  LIBS recipes safe_input opencv_imgcodecs opencv_imgproc
  LABELS unit)
# GCC 12 reports false -Wrestrict on std::string assignment/concatenation at -O2 (GCC bug 105651).
target_compile_options(test_recipes PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)

# `cell teach` end to end: runs the real binary, judges with the line's Inspector.
# no_sanitize: about 10 s optimised, minutes under ASan (the matcher's search is the cost).
# Registered twice so each run stays under a minute: the gears taught with l1 and l2 on their own.
add_executable(test_teach test_teach.cpp recipe_fixture.cpp)
target_link_libraries(test_teach PRIVATE cell_doctest_main cell_app recipes opencv_imgcodecs opencv_imgproc)
target_include_directories(test_teach PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # "support/....hpp"
target_compile_definitions(test_teach PRIVATE CELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CELL_BINARY_DIR="${PROJECT_BINARY_DIR}"
  CELL_EXE="$<TARGET_FILE:cell>")
cell_target_defaults(test_teach)
add_dependencies(test_teach cell)
target_compile_options(test_teach PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
add_test(NAME test_teach COMMAND test_teach "--test-case-exclude=teach_l*_from_simulated_gears*")
add_test(NAME test_teach_l1_l2 COMMAND test_teach "--test-case=teach_l*_from_simulated_gears*")
set_tests_properties(test_teach test_teach_l1_l2 PROPERTIES LABELS "unit;no_sanitize")

cell_add_test(test_recipe_cli
  SOURCES test_recipe_cli.cpp recipe_fixture.cpp
  LIBS recipes opencv_imgcodecs opencv_imgproc
  LABELS unit)
target_compile_definitions(test_recipe_cli PRIVATE CELL_EXE="$<TARGET_FILE:cell>")
add_dependencies(test_recipe_cli cell)
target_compile_options(test_recipe_cli PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)

# OpenCV's own pixel limit, put in force for the process by re-executing with the variable set.
# The control case runs the same probe without it: OpenCV then decodes the 25 Mpx image.
add_executable(opencv_pixel_limit_probe opencv_pixel_limit_probe.cpp)
target_link_libraries(opencv_pixel_limit_probe PRIVATE safe_input opencv_imgcodecs)
cell_target_defaults(opencv_pixel_limit_probe)
add_test(NAME test_opencv_pixel_limit COMMAND env -u OPENCV_IO_MAX_IMAGE_PIXELS $<TARGET_FILE:opencv_pixel_limit_probe>)
add_test(NAME test_opencv_pixel_limit_control
  COMMAND env -u OPENCV_IO_MAX_IMAGE_PIXELS $<TARGET_FILE:opencv_pixel_limit_probe> --without-limit)
set_tests_properties(test_opencv_pixel_limit PROPERTIES LABELS unit PASS_REGULAR_EXPRESSION "refused: over OpenCV's pixel limit")
set_tests_properties(test_opencv_pixel_limit_control PROPERTIES LABELS unit WILL_FAIL TRUE)
