# psa_preprocess: ground segmentation, clustering, cluster filters and box fitting.
file(GLOB_RECURSE PSA_PREPROCESS_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(psa_preprocess STATIC ${PSA_PREPROCESS_SOURCES})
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
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/viz/CMakeLists.txt)
  add_subdirectory(viz)
endif()
add_subdirectory(tools)
add_subdirectory(bench)
