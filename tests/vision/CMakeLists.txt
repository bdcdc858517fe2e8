# Vision: score maps against a nested-loop reference and OpenCV, search accuracy, verification.
cell_add_test(test_vision_scores SOURCES test_scores.cpp LIBS cell_vision LABELS unit)
# The kernel test compares the scalar and AVX2 kernels directly (internal header).
target_include_directories(test_vision_scores PRIVATE ${PROJECT_SOURCE_DIR}/cell/vision/src)
cell_add_test(test_vision_search SOURCES test_search.cpp LIBS cell_vision LABELS unit)
cell_add_test(test_vision_verify SOURCES test_verify.cpp LIBS cell_vision LABELS unit)
# The simulator's own gear renders through locate + verify (the sim library draws, vision judges).
cell_add_test(test_vision_sim_gears SOURCES test_sim_gears.cpp LIBS cell_vision cell_sim LABELS unit)
cell_add_test(test_vision_caliper SOURCES test_caliper.cpp LIBS cell_vision LABELS unit)
# The least-squares refinement, scalar against AVX2 (internal header).
cell_add_test(test_vision_refine SOURCES test_refine.cpp LIBS cell_vision LABELS unit)
target_include_directories(test_vision_refine PRIVATE ${PROJECT_SOURCE_DIR}/cell/vision/src)
# Parts drawn by the test's own code, taught through the teach code path, judged by the Inspector.
cell_add_test(test_vision_drawn_teach SOURCES test_drawn_teach.cpp LIBS cell_app LABELS unit)
# Templates cut from photographs Debian ships (opencv-doc), found blind in the turned photograph.
# Not in the suite yet: 2 of its 24 cases (48 and 64 px templates) are still missed; built so it can
# be run by hand (build/tests/vision/test_vision_photo_search).
add_executable(test_vision_photo_search test_photo_search.cpp)
target_link_libraries(test_vision_photo_search PRIVATE cell_doctest_main cell_vision opencv_imgcodecs)
# Drawn products and scenes against the plain reference search (CELL_VISION_PROPERTY_CASES=N for more).
# Not in the suite yet: 4 of its 102 instances are still missed (see the branch's report); built so it
# can be run by hand (build/tests/vision/test_vision_search_property).
add_executable(test_vision_search_property test_search_property.cpp)
target_link_libraries(test_vision_search_property PRIVATE cell_doctest_main cell_vision)
