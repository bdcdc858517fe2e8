add_library(cell_camera INTERFACE)
target_include_directories(cell_camera INTERFACE include)
target_link_libraries(cell_camera INTERFACE plc_io ${OpenCV_LIBS})
