# psa_data: dataset readers/writers, dataset discovery, learning maps.
file(GLOB PSA_DATA_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(psa_data STATIC ${PSA_DATA_SOURCES})
psa_public_headers(psa_data ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_data)
target_link_libraries(psa_data PUBLIC psa_common Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE yaml-cpp)

# Data tables live in editable files and are compiled in, so the tools stay relocatable.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sensors/sensors.yaml)
  psa_embed_text(TARGET psa_data NAME sensors_yaml FILE sensors/sensors.yaml)
endif()
psa_embed_text(TARGET psa_data NAME semantickitti_map_yaml FILE maps/semantickitti.yaml)
psa_embed_text(TARGET psa_data NAME nuscenes_map_yaml FILE maps/nuscenes.yaml)
psa_embed_text(TARGET psa_data NAME waymo_map_yaml FILE maps/waymo.yaml)

# psa_data_pcl: PCD and PLY through PCL. A separate library so PCL never reaches psa_data's users (the trainer
# links psa_data without PCL). Linking it registers the readers with read_frame(): the --undefined option pulls
# the registering object file out of the archive even when no code calls into it directly.
file(GLOB PSA_DATA_PCL_SOURCES CONFIGURE_DEPENDS src/pcl/*.cpp)
add_library(psa_data_pcl STATIC ${PSA_DATA_PCL_SOURCES})
target_link_libraries(psa_data_pcl PUBLIC psa_data PRIVATE pcl_common pcl_io)
target_include_directories(psa_data_pcl PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(psa_data_pcl PRIVATE ${PCL_DEFINITIONS})
target_link_options(psa_data_pcl INTERFACE "LINKER:--undefined=psa_data_pcl_register_formats")
if(PSA_TRAINER_ONLY)
  set_target_properties(psa_data_pcl PROPERTIES EXCLUDE_FROM_ALL ON)  # no PCL in that build
else()
  psa_install_libraries(psa_data_pcl)
endif()

# The synthetic LiDAR generator (psa-synth) is its own library on top of psa_data.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/synth/CMakeLists.txt)
  add_subdirectory(synth)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tools/CMakeLists.txt)
  add_subdirectory(tools)
endif()
