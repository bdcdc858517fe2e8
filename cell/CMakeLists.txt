# cell: the controller. One library per subfolder; vision and tracking are pure (no I/O, no clock).
add_subdirectory(vision)
add_subdirectory(tracking)
add_subdirectory(camera)
add_subdirectory(line)
add_subdirectory(services)
add_subdirectory(sim)
add_subdirectory(app)
