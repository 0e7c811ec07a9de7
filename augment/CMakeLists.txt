# psa_augment: beam-pattern re-rendering and view augmentations on a scene (points + cluster ids + boxes).
# The trainer links it on GPU machines, so it depends on psa_common and psa_data only (no PCL, CGAL, OpenCV).
add_library(psa_augment STATIC
  src/beam_augment.cpp
  src/beam_render.cpp
  src/pipeline.cpp
  src/random.cpp
  src/scan_rings.cpp
  src/scene.cpp
  src/scene_from_caches.cpp
  src/small_object_sampling.cpp
  src/two_view.cpp
  src/view_ops.cpp
)
psa_public_headers(psa_augment ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_augment)
target_link_libraries(psa_augment PUBLIC psa_common psa_data PRIVATE yaml-cpp)
psa_embed_text(TARGET psa_augment NAME augment_default_pipeline_yaml FILE configs/default.yaml)

add_executable(psa-augment-bench bench/bench_beam_render.cpp)
target_link_libraries(psa-augment-bench PRIVATE psa_augment)

# The preview tool reads PCD/PLY and writes PNGs: it needs PCL and OpenCV, which the trainer-only build leaves out.
if(NOT PSA_TRAINER_ONLY)
  add_library(psa_augment_preview STATIC preview/src/preview.cpp)
  target_include_directories(psa_augment_preview PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/preview/include)  # not installed: OpenCV stays out of the package
  target_link_libraries(psa_augment_preview PUBLIC psa_augment PRIVATE psa::opencv)
  add_executable(psa-augment tools/psa_augment.cpp)
  target_link_libraries(psa-augment PRIVATE psa_augment psa_augment_preview psa_data_pcl CLI11::CLI11)
  psa_install_tools(psa-augment)
endif()
