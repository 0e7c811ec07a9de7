# Test helpers: the path to ../shared (real frames, reference outputs) is passed in, and tests skip
# with a message when it is absent.
get_filename_component(PSA_SHARED_DIR ${PROJECT_SOURCE_DIR}/../shared ABSOLUTE)

# psa_add_test(<name> SOURCES ... LIBS ...): one GoogleTest executable, every TEST registered in CTest.
function(psa_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} psa_test_support GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

add_library(psa_test_support STATIC support/test_support.cpp)
target_include_directories(psa_test_support PUBLIC support)
target_link_libraries(psa_test_support PUBLIC psa_common GTest::gtest)
# Where tests find ../shared and the tool binaries; $PSA_SHARED_DIR / $PSA_BIN_DIR override them at run time.
target_compile_definitions(psa_test_support PRIVATE
  PSA_DEFAULT_SHARED_DIR="${PSA_SHARED_DIR}" PSA_DEFAULT_BIN_DIR="${PROJECT_BINARY_DIR}/bin")

# One folder per area; each has its own CMakeLists.txt.
foreach(area common cache data synth preprocess boxes trainer augment viz fuzz reliability install)
  if(area STREQUAL "trainer" AND NOT TARGET psa_trainer)
    continue()  # -DPSA_BUILD_TRAINER=OFF
  endif()
  if(PSA_TRAINER_ONLY AND area MATCHES "^(preprocess|boxes|viz|fuzz|reliability|install)$")
    continue()  # the trainer-only (GPU) build has no PCL, CGAL or OpenCV
  endif()
  add_subdirectory(${area})
endforeach()
