# The simulated line's renderer: unit tests, and a demo that writes example frames and times them.
cell_add_test(test_sim_render SOURCES test_render.cpp LIBS cell_sim LABELS unit)

add_executable(sim_render_demo render_demo.cpp)
target_link_libraries(sim_render_demo PRIVATE cell_sim opencv_imgcodecs)
cell_target_defaults(sim_render_demo)
