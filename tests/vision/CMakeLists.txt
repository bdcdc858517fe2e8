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
# Templates cut from photographs Debian ships (opencv-doc, installed by scripts/setup.sh; the test
# fails without them), found blind in the turned photograph.
cell_add_test(test_vision_photo_search SOURCES test_photo_search.cpp LIBS cell_vision opencv_imgcodecs LABELS unit)
# Drawn products and scenes against the plain reference search (CELL_VISION_PROPERTY_CASES=N for more).
cell_add_test(test_vision_search_property SOURCES test_search_property.cpp LIBS cell_vision LABELS unit)
# Blobs to parts: footprint, fragment joining and border centres on parts drawn by the test.
cell_add_test(test_vision_part_blobs SOURCES test_part_blobs.cpp LIBS cell_vision LABELS unit)
# One more family drawn by the test (an L-bracket with three holes) with four kinds of 2-3 mm
# defect, taught and judged in whole frames under changed light (CELL_DRAWN_PARTS=200 for the issue's 200).
# Not under the sanitizers: a teach and 40 whole-frame searches per method are minutes there, and
# the code they run is test_vision_drawn_teach's, which the sanitizers do cover.
cell_add_test(test_vision_drawn_families SOURCES test_drawn_families.cpp LIBS cell_app LABELS unit no_sanitize)
