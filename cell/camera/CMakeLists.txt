# cell_camera: the Camera interface and its real backends (Aravis GigE/USB3 Vision, V4L2 through
# OpenCV, recorded footage), the recorder and the reconnecting wrapper. The simulated camera lives
# in cell/sim and is handed to make_camera().
add_library(cell_camera
  src/aravis_camera.cpp
  src/camera_list.cpp
  src/camera_log.cpp
  src/file_camera.cpp
  src/frame_recorder.cpp
  src/frame_stamps.cpp
  src/frame_watchdog.cpp
  src/make_camera.cpp
  src/pixel_format.cpp
  src/reconnecting_camera.cpp
  src/recorded_belt.cpp
  src/sidecar.cpp
  src/v4l2_camera.cpp
)
target_include_directories(cell_camera PUBLIC include)
target_link_libraries(cell_camera PUBLIC plc_io ${OpenCV_LIBS}
  PRIVATE PkgConfig::ARAVIS spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json Threads::Threads)
cell_target_defaults(cell_camera)

# cell_camera_fake: Aravis's in-process GigE Vision fake camera with a frame-drawing callback, and
# the private network namespace every Aravis test and benchmark runs in. For tests, benchmarks and
# the simulated line over real GVSP; never for a real line.
add_library(cell_camera_fake
  src/gv_fake_camera.cpp
  src/private_network.cpp
)
target_include_directories(cell_camera_fake PUBLIC include)
target_link_libraries(cell_camera_fake PUBLIC cell_camera PRIVATE PkgConfig::ARAVIS fmt::fmt)
cell_target_defaults(cell_camera_fake)
