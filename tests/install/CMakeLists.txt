# `cmake --install` of this build into a scratch prefix, then a small out-of-tree project that find_package()s
# psa-ssl from it, builds against the installed libraries and runs (docs/architecture.md). The prefix lies in the
# build tree and is recreated by every run.
# A sanitizer build's libraries need the sanitizer runtimes in whatever links them.
set(PSA_CONSUMER_FLAGS "")
if(PSA_SANITIZE)
  set(PSA_CONSUMER_FLAGS "-fsanitize=address,undefined")
endif()
add_test(NAME test_install_consumer
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DCONSUMER_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-check -DGENERATOR=${CMAKE_GENERATOR}
                 -DCXX_COMPILER=${CMAKE_CXX_COMPILER} -DBUILD_TYPE=${CMAKE_BUILD_TYPE} "-DFLAGS=${PSA_CONSUMER_FLAGS}"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_install.cmake)
set_tests_properties(test_install_consumer PROPERTIES TIMEOUT 900)
