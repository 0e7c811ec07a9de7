psa_add_test(test_common SOURCES
  test_error.cpp test_point_cloud.cpp test_box3d.cpp test_box_overlap.cpp test_atomic_file.cpp
  test_config.cpp test_progress.cpp test_hash.cpp test_memory.cpp
  LIBS psa_common)
