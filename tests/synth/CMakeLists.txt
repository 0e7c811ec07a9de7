psa_add_test(test_synth SOURCES
  test_sensor_model.cpp test_boxes_json.cpp test_random.cpp test_primitives.cpp test_ground.cpp
  test_scene.cpp test_ray_caster.cpp test_frame_stats.cpp test_synth_cli.cpp test_kitti_export.cpp synth_test_env.cpp
  LIBS psa_synth)
target_compile_definitions(test_synth PRIVATE PSA_SYNTH_TEST_SHARED_DIR="${PSA_SHARED_DIR}"
                                              PSA_SYNTH_TEST_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
# The end-to-end tests run the built tool.
add_dependencies(test_synth psa-synth)
