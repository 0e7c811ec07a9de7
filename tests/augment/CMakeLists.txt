psa_add_test(test_augment SOURCES test_random.cpp test_scene.cpp test_beam_render.cpp test_beam_augment.cpp
  test_view_ops.cpp test_pipeline.cpp test_two_view.cpp LIBS psa_augment psa_data)
if(TARGET psa-augment)
  psa_add_test(test_psa_augment_cli SOURCES test_psa_augment_cli.cpp LIBS psa_data)
  add_dependencies(test_psa_augment_cli psa-augment)
endif()
