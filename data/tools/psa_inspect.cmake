# psa-inspect: prints and verifies cluster/box caches (docs/formats.md), and --verify checks a whole dataset's
# caches (docs/distributed.md).
add_executable(psa-inspect ${CMAKE_CURRENT_LIST_DIR}/psa_inspect.cpp)
target_link_libraries(psa-inspect PRIVATE psa_common psa_data nlohmann_json::nlohmann_json CLI11::CLI11)
# psa_data_pcl registers the PCD/PLY readers, so --frame and --verify work for those frames too; the
# trainer-only (GPU) build has no PCL and reads .bin/.npy frames only.
if(TARGET psa_data_pcl)
  target_link_libraries(psa-inspect PRIVATE psa_data_pcl)
endif()
psa_install_tools(psa-inspect)
