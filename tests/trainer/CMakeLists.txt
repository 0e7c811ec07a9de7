# Trainer tests. A libtorch test binary needs about 0.6 s just to start, and gtest_discover_tests (psa_add_test)
# would start one process per TEST, so each binary here is a single CTest entry instead.
function(psa_add_torch_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} psa_test_support GTest::gtest GTest::gtest_main)
  add_test(NAME ${name} COMMAND ${name})
endfunction()

psa_add_torch_test(test_trainer_core SOURCES test_voxelize.cpp test_coordinates.cpp test_sparse_ops.cpp LIBS psa_trainer)
psa_add_torch_test(test_trainer_conv SOURCES test_sparse_conv.cpp test_row_gemm.cpp LIBS psa_trainer)
# The row kernels are private to psa_trainer; their test reaches the header directly.
target_include_directories(test_trainer_conv PRIVATE ${PROJECT_SOURCE_DIR}/trainer/src)
psa_add_torch_test(test_trainer_model SOURCES test_minkunet.cpp LIBS psa_trainer)

# Sub-areas (each with its own CMakeLists.txt).
foreach(sub ssl data train seg det distributed interop)
  add_subdirectory(${sub})
endforeach()
