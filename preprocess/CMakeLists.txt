# psa_preprocess: ground segmentation, clustering, cluster filters and box fitting.
add_library(psa_preprocess STATIC
  src/batch/batch_runner.cpp
  src/boxes/aggregation_chunks.cpp
  src/boxes/bev_alignment.cpp
  src/boxes/bev_rectangle.cpp
  src/boxes/box_eval.cpp
  src/boxes/box_fit.cpp
  src/boxes/cluster_filters.cpp
  src/boxes/fitboxes_batch.cpp
  src/boxes/frame_boxes.cpp
  src/boxes/local_ground.cpp
  src/boxes/lshape_fit.cpp
  src/boxes/min_area_rectangle.cpp
  src/boxes/pca_rectangle.cpp
  src/boxes/temporal_aggregation.cpp
  src/cluster/cluster_batch.cpp
  src/cluster/cluster_pipeline.cpp
  src/cluster/hdbscan_mst.cpp
  src/cluster/hdbscan_params.cpp
  src/cluster/hdbscan_tree.cpp
  src/cluster/kdtree.cpp
  src/cluster/rand_index.cpp
  src/ground/ground_eval.cpp
  src/ground/ground_run.cpp
  src/ground/patchworkpp.cpp
  src/ground/patchworkpp_params.cpp
  src/ground/ransac_refine.cpp
)
psa_public_headers(psa_preprocess ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_preprocess)
target_link_libraries(psa_preprocess PUBLIC psa_common psa_data Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE CGAL::CGAL ${PCL_LIBRARIES})
target_include_directories(psa_preprocess SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(psa_preprocess PRIVATE ${PCL_DEFINITIONS})
# The kNN's AVX-512 kernel must compute distances exactly like the scalar code; GCC would otherwise contract
# a*b + c into fused multiply-adds there (they round once, not twice).
set_source_files_properties(src/cluster/kdtree.cpp src/cluster/hdbscan_mst.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

# Visualisation (OpenCV) is its own library so the rest of psa_preprocess stays free of it.
add_subdirectory(viz)
add_subdirectory(tools)
add_subdirectory(bench)
