# cell_camera: the Camera interface and its real backends (Aravis GigE/USB3 Vision, OpenCV
# VideoCapture). The simulated camera lives in cell/sim and is handed to make_camera().
add_library(cell_camera
  src/aravis_camera.cpp
  src/frame_stamps.cpp
  src/frame_watchdog.cpp
  src/make_camera.cpp
  src/video_capture_camera.cpp
)
target_include_directories(cell_camera PUBLIC include)
target_link_libraries(cell_camera PUBLIC plc_io ${OpenCV_LIBS} PRIVATE PkgConfig::ARAVIS)
cell_target_defaults(cell_camera)
