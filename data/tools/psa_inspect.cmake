# psa-inspect: prints and verifies cluster/box caches (docs/formats.md).
add_executable(psa-inspect ${CMAKE_CURRENT_LIST_DIR}/psa_inspect.cpp)
# psa_data_pcl registers the PCD/PLY readers, so --frame works for those frames too.
target_link_libraries(psa-inspect PRIVATE psa_common psa_data psa_data_pcl nlohmann_json::nlohmann_json CLI11::CLI11)
