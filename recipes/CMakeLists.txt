# safe_input: guarded reading of configuration YAML and images (limits checked before parsing
# or decoding). Shared by recipes, calibration and any other start-up configuration reader.
add_library(safe_input
  safe_input/src/yaml.cpp
  safe_input/src/image.cpp
  safe_input/src/input_error.cpp
)
target_include_directories(safe_input PUBLIC safe_input/include)
target_link_libraries(safe_input PUBLIC opencv_core PRIVATE opencv_imgcodecs opencv_imgproc
  yaml-cpp)
cell_target_defaults(safe_input)

# recipes: the recipe model, YAML loader and validator; shipped products live in products/ as data.
add_library(recipes
  src/recipe.cpp
  src/schema.cpp
  src/load.cpp
  src/library.cpp
)
target_include_directories(recipes PUBLIC include)
target_link_libraries(recipes PUBLIC ${OpenCV_LIBS} yaml-cpp safe_input)
cell_target_defaults(recipes)
