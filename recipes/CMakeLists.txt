# recipes: the recipe model, YAML loader and validator; shipped products live in products/ as data.
add_library(recipes
  src/recipe.cpp
)
target_include_directories(recipes PUBLIC include)
target_link_libraries(recipes PUBLIC ${OpenCV_LIBS} yaml-cpp)
cell_target_defaults(recipes)
