# Benchmarks: plain programs printing side-by-side numbers (never timed assertions in tests).
add_executable(bench_ground bench_ground.cpp)
target_link_libraries(bench_ground PRIVATE psa_preprocess psa_data nlohmann_json::nlohmann_json)
add_executable(bench_hdbscan bench_hdbscan.cpp)
target_link_libraries(bench_hdbscan PRIVATE psa_preprocess psa_data nlohmann_json::nlohmann_json)
include(${CMAKE_CURRENT_SOURCE_DIR}/boxes.cmake)
