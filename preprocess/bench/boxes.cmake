# Box fitting benchmark (docs/boxes.md); included by preprocess/bench/CMakeLists.txt.
add_executable(bench_boxes ${CMAKE_CURRENT_LIST_DIR}/bench_boxes.cpp)
target_link_libraries(bench_boxes PRIVATE psa_preprocess psa_data)
