# cell_sim: the simulated line (belt, camera, products with defects, reject arm) behind the same
# interfaces the real line uses, and its truth for scoring a run.
add_library(cell_sim
  src/line.cpp
  src/twins.cpp
  src/frame_pump.cpp
  src/scoring.cpp
  src/render.cpp
  src/render_gear.cpp
  src/render_can.cpp
  src/render_belt.cpp
  src/render_compose.cpp
  src/render_view.cpp
  src/sim_head.cpp
)
target_include_directories(cell_sim PUBLIC include)
target_link_libraries(cell_sim PUBLIC cell_line cell_camera plc_io calibration fmt::fmt opencv_core opencv_imgproc)
cell_target_defaults(cell_sim)
