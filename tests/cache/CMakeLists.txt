psa_add_test(test_cache SOURCES
  cache_test_util.cpp
  test_cache_header.cpp test_cluster_cache.cpp test_box_cache.cpp test_freshness.cpp test_labels_i32.cpp
  test_psa_inspect.cpp
  LIBS psa_common psa_data nlohmann_json::nlohmann_json)
# The end-to-end tests run the built tool.
if(TARGET psa-inspect)
  add_dependencies(test_cache psa-inspect)
endif()
