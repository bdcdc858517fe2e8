cell_add_test(test_recipes
  SOURCES test_safe_input.cpp test_recipe_load.cpp test_recipe_corpus.cpp test_recipe_library.cpp
    test_recipe_docs.cpp recipe_fixture.cpp
  LIBS recipes safe_input opencv_imgcodecs opencv_imgproc
  LABELS unit)
# GCC 12 reports false -Wrestrict on std::string assignment/concatenation at -O2 (GCC bug 105651).
target_compile_options(test_recipes PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
