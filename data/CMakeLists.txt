# psa_data: dataset readers/writers, dataset discovery, learning maps.
add_library(psa_data STATIC
  src/boxes_json.cpp
  src/cache_inspect.cpp
  src/cache_verify.cpp
  src/dataset.cpp
  src/frame.cpp
  src/frame_format.cpp
  src/frame_reader_registry.cpp
  src/gt_boxes.cpp
  src/input_file.cpp
  src/json_lines.cpp
  src/kitti.cpp
  src/kitti_object.cpp
  src/learning_map.cpp
  src/npy.cpp
  src/nuscenes.cpp
  src/nuscenes_lidarseg_index.cpp
  src/poses.cpp
  src/ring_sidecar.cpp
  src/sensor_model.cpp
  src/torch_pickle.cpp
  src/waymo.cpp
)
psa_public_headers(psa_data ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_data)
target_link_libraries(psa_data PUBLIC psa_common Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE yaml-cpp)

# Data tables live in editable files and are compiled in, so the tools stay relocatable.
psa_embed_text(TARGET psa_data NAME sensors_yaml FILE sensors/sensors.yaml)
psa_embed_text(TARGET psa_data NAME semantickitti_map_yaml FILE maps/semantickitti.yaml)
psa_embed_text(TARGET psa_data NAME nuscenes_map_yaml FILE maps/nuscenes.yaml)
psa_embed_text(TARGET psa_data NAME waymo_map_yaml FILE maps/waymo.yaml)

# psa_data_pcl: PCD and PLY through PCL. A separate library so PCL never reaches psa_data's users (the trainer
# links psa_data without PCL). Linking it registers the readers with read_frame(): the --undefined option pulls
# the registering object file out of the archive even when no code calls into it directly. The trainer-only (GPU)
# build has no PCL and no such target; its users test for it with if(TARGET psa_data_pcl).
if(NOT PSA_TRAINER_ONLY)
  add_library(psa_data_pcl STATIC
    src/pcl/cloud2_conversion.cpp
    src/pcl/header_checks.cpp
    src/pcl/pcd.cpp
    src/pcl/ply.cpp
    src/pcl/register_formats.cpp
  )
  target_link_libraries(psa_data_pcl PUBLIC psa_data PRIVATE pcl_common pcl_io)
  target_include_directories(psa_data_pcl PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(psa_data_pcl PRIVATE ${PCL_DEFINITIONS})
  target_link_options(psa_data_pcl INTERFACE "LINKER:--undefined=psa_data_pcl_register_formats")
  psa_install_libraries(psa_data_pcl)
endif()

# The synthetic LiDAR generator (psa-synth) is its own library on top of psa_data.
add_subdirectory(synth)
add_subdirectory(tools)
