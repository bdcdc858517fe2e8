# cell_vision: pure image algorithms (detector, matcher L1/L2/NCC, golden-template check).
# No I/O, no clock, no threads, no logging: links OpenCV core and imgproc only.
add_library(cell_vision
  src/detector.cpp
  src/match.cpp
  src/refine.cpp
  src/kernels_scalar.cpp
  src/kernels_avx2.cpp
  src/kernels_vnni.cpp
  src/verify.cpp
  src/caliper.cpp
  src/part_blobs.cpp
)
# The detector's lighting sum is a simd reduction (the OpenMP pragma only, no OpenMP runtime).
set_source_files_properties(src/detector.cpp PROPERTIES COMPILE_OPTIONS "-fopenmp-simd")
# Only the AVX2 and AVX-VNNI kernels are compiled for those instruction sets; they are entered
# after a run-time CPU check.
set_source_files_properties(src/kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
set_source_files_properties(src/kernels_vnni.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mavxvnni")
target_include_directories(cell_vision PUBLIC include)
target_link_libraries(cell_vision PUBLIC opencv_core opencv_imgproc)
cell_target_defaults(cell_vision)
