# psa-detect (3-D object detection: train, predict) on the KITTI object layout; docs/detection.md.
add_executable(psa-detect ${CMAKE_CURRENT_LIST_DIR}/psa_detect.cpp)
target_link_libraries(psa-detect PRIVATE psa_trainer)
add_executable(bench_detect ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_detect.cpp)
target_link_libraries(bench_detect PRIVATE psa_trainer)
psa_install_tools(psa-detect)
