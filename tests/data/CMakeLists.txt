psa_add_test(test_data SOURCES
  test_kitti.cpp test_nuscenes.cpp test_npy.cpp test_waymo.cpp test_ring_sidecar.cpp test_frame.cpp
  test_dataset.cpp test_learning_map.cpp test_real_frames.cpp test_kitti_object.cpp test_gt_boxes.cpp
  test_torch_pickle.cpp test_poses.cpp
  LIBS psa_data)
if(TARGET psa_data_pcl)  # not in the trainer-only build
  psa_add_test(test_data_pcl SOURCES test_pcl_formats.cpp LIBS psa_data_pcl)
  # Not a test: times read_frame() on the real frames (docs/datasets.md).
  add_executable(bench_read_frames bench_read_frames.cpp)
  target_link_libraries(bench_read_frames PRIVATE psa_data_pcl)
endif()
# psa-inspect --verify end to end (runs psa-cluster, so only where the preprocessing tools are built).
if(TARGET psa-cluster AND TARGET psa-inspect)
  psa_add_test(test_psa_inspect_verify SOURCES test_psa_inspect_verify.cpp LIBS psa_data nlohmann_json::nlohmann_json)
  add_dependencies(test_psa_inspect_verify psa-inspect psa-cluster)
endif()
