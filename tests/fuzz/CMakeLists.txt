# Fuzz targets for every parser of outside input (docs/reliability.md).
#   -DPSA_FUZZ=ON (clang; scripts/fuzz.sh): one libFuzzer binary fuzz_<target> per targets/fuzz_<target>.cpp.
#   OFF (the normal build): test_fuzz_replay runs every target over corpus/<target>/ and regressions/<target>/,
#   so each crasher found and fixed stays a CI test.
option(PSA_FUZZ "Build libFuzzer targets (needs clang; configure with the fuzzer-no-link flags, see scripts/fuzz.sh)" OFF)

set(PSA_FUZZ_TARGET_SOURCES
  targets/fuzz_augment_pipeline.cpp
  targets/fuzz_box_cache.cpp
  targets/fuzz_boxes_json.cpp
  targets/fuzz_cluster_cache.cpp
  targets/fuzz_config_yaml.cpp
  targets/fuzz_frame_list.cpp
  targets/fuzz_kitti_bin.cpp
  targets/fuzz_kitti_calib.cpp
  targets/fuzz_kitti_label.cpp
  targets/fuzz_kitti_poses.cpp
  targets/fuzz_learning_map.cpp
  targets/fuzz_npy.cpp
  targets/fuzz_nuscenes_lidarseg.cpp
  targets/fuzz_nuscenes_pcd_bin.cpp
  targets/fuzz_pcd.cpp
  targets/fuzz_ply.cpp
  targets/fuzz_semantickitti_label.cpp
  targets/fuzz_sensor_table.cpp
  targets/fuzz_side_files.cpp
  targets/fuzz_torch_pickle.cpp
)
set(PSA_FUZZ_LIBS psa_data psa_data_pcl psa_augment psa_common)

if(PSA_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PSA_FUZZ needs clang (libFuzzer); got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  foreach(src ${PSA_FUZZ_TARGET_SOURCES})
    get_filename_component(target ${src} NAME_WE)
    add_executable(${target} ${src} fuzz_support.cpp)
    target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(${target} PRIVATE PSA_FUZZ_LIBFUZZER)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(${target} PRIVATE ${PSA_FUZZ_LIBS})
    list(APPEND PSA_FUZZ_TARGETS ${target})
  endforeach()
  add_custom_target(fuzz_targets DEPENDS ${PSA_FUZZ_TARGETS})
endif()

psa_add_test(test_fuzz_replay SOURCES test_fuzz_replay.cpp fuzz_support.cpp ${PSA_FUZZ_TARGET_SOURCES}
  LIBS ${PSA_FUZZ_LIBS})
target_include_directories(test_fuzz_replay PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(test_fuzz_replay PRIVATE PSA_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# Writes the generated part of the seed corpus (run once; the files are committed). Not built by default.
add_executable(psa-make-fuzz-corpus EXCLUDE_FROM_ALL make_corpus.cpp)
target_link_libraries(psa-make-fuzz-corpus PRIVATE ${PSA_FUZZ_LIBS})
target_link_libraries(psa-make-fuzz-corpus PRIVATE pcl_common pcl_io)
target_include_directories(psa-make-fuzz-corpus PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(psa-make-fuzz-corpus PRIVATE ${PCL_DEFINITIONS})
