# Box fitting, cluster filters, evaluation, psa-fitboxes and psa-view (docs/boxes.md).
psa_add_test(test_boxes SOURCES
  test_lshape.cpp test_rectangle_fits.cpp test_cluster_filters.cpp test_frame_boxes.cpp
  test_box_eval.cpp test_boxes_real.cpp test_temporal_aggregation.cpp test_bev_alignment.cpp
  LIBS psa_preprocess psa_data)
psa_add_test(test_boxes_cli SOURCES test_psa_fitboxes_cli.cpp test_psa_view_cli.cpp boxes_test_data.cpp
  LIBS psa_preprocess psa_data psa::opencv nlohmann_json::nlohmann_json)
# The end-to-end tests run the built tools.
add_dependencies(test_boxes_cli psa-fitboxes psa-view)
psa_add_test(test_fitboxes_aggregate_cli SOURCES test_psa_fitboxes_aggregate_cli.cpp LIBS psa_preprocess psa_data)
add_dependencies(test_fitboxes_aggregate_cli psa-fitboxes psa-synth psa-cluster)
