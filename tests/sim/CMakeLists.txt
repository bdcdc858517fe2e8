# The simulated line's renderer: unit tests, and a demo that writes example frames and times them.
cell_add_test(test_sim_render SOURCES test_render.cpp LIBS cell_sim LABELS unit)

add_executable(sim_render_demo render_demo.cpp)
target_link_libraries(sim_render_demo PRIVATE cell_sim opencv_imgcodecs)
cell_target_defaults(sim_render_demo)

# The head camera's view, rendered from the simulated head's pose, seen by the cell's detector.
cell_add_test(test_sim_head_view SOURCES test_head_view.cpp LIBS cell_sim cell_vision calibration LABELS unit)
