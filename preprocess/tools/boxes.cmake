# Box fitting and viewing tools (docs/boxes.md); included by preprocess/tools/CMakeLists.txt.
add_executable(psa-fitboxes ${CMAKE_CURRENT_LIST_DIR}/psa_fitboxes.cpp)
target_link_libraries(psa-fitboxes PRIVATE psa_preprocess psa_data nlohmann_json::nlohmann_json)
if(TARGET psa_data_pcl)
  target_link_libraries(psa-fitboxes PRIVATE psa_data_pcl)
endif()

add_executable(psa-view ${CMAKE_CURRENT_LIST_DIR}/psa_view.cpp)
target_link_libraries(psa-view PRIVATE psa_viz psa_preprocess psa_data)
if(TARGET psa_data_pcl)
  target_link_libraries(psa-view PRIVATE psa_data_pcl)
endif()
psa_install_tools(psa-fitboxes psa-view)
