# psa_synth: procedural street scenes, a ray caster for the sensor models in data/sensors/sensors.yaml, and the
# SemanticKITTI-layout dataset writer behind psa-synth.
add_library(psa_synth STATIC
  src/dataset_writer.cpp
  src/frame_stats.cpp
  src/ground.cpp
  src/kitti_export.cpp
  src/object_shapes.cpp
  src/primitives.cpp
  src/random.cpp
  src/ray_caster.cpp
  src/scene.cpp
  src/scene_generator.cpp
)
psa_public_headers(psa_synth ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_synth)
target_link_libraries(psa_synth PUBLIC psa_data psa_common Threads::Threads)

# Benchmark and statistics helpers (not tests): scripts/bench_synth.sh and scripts/synth_stats.sh run them.
add_executable(psa-synth-bench bench/bench_synth.cpp)
target_link_libraries(psa-synth-bench PRIVATE psa_synth)
add_executable(psa-synth-stats bench/synth_stats.cpp)
target_link_libraries(psa-synth-stats PRIVATE psa_synth)
