# Thin main()s of the preprocessing tools.
add_executable(psa-ground psa_ground.cpp)
target_link_libraries(psa-ground PRIVATE psa_preprocess psa_data nlohmann_json::nlohmann_json)
if(TARGET psa_data_pcl)
  target_link_libraries(psa-ground PRIVATE psa_data_pcl)
endif()

add_executable(psa-cluster psa_cluster.cpp)
target_link_libraries(psa-cluster PRIVATE psa_preprocess psa_data nlohmann_json::nlohmann_json)
if(TARGET psa_data_pcl)
  target_link_libraries(psa-cluster PRIVATE psa_data_pcl)
endif()

# Box fitting and viewing tools (psa-fitboxes, psa-view).
include(${CMAKE_CURRENT_SOURCE_DIR}/boxes.cmake)
psa_install_tools(psa-ground psa-cluster)
