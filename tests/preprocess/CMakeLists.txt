psa_add_test(test_ground SOURCES test_patchworkpp.cpp test_ground_eval.cpp test_ground_real.cpp
  LIBS psa_preprocess psa_data nlohmann_json::nlohmann_json)
psa_add_test(test_hdbscan SOURCES test_hdbscan.cpp LIBS psa_preprocess)
psa_add_test(test_batch_runner SOURCES test_batch_runner.cpp LIBS psa_preprocess)
psa_add_test(test_psa_cluster_cli SOURCES test_psa_cluster_cli.cpp LIBS psa_data nlohmann_json::nlohmann_json)
add_dependencies(test_psa_cluster_cli psa-cluster psa-ground)
