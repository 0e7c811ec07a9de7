# Run by CTest (tests/install/CMakeLists.txt): install BUILD_DIR into WORK_DIR/prefix, configure, build and run the
# consumer project against it, and check that the installed tools run.
function(run_step what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
run_step("cmake --install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
foreach(required include/psa/common/version.hpp include/psa/preprocess/cluster/hdbscan.hpp lib/cmake/psa-ssl/psa-sslConfig.cmake)
  if(NOT EXISTS ${prefix}/${required})
    message(FATAL_ERROR "the installed prefix lacks ${required}")
  endif()
endforeach()
run_step("psa-cluster --version" ${prefix}/bin/psa-cluster --version)
message(STATUS "installed psa-cluster: ${last_output}")

run_step("configure the consumer" ${CMAKE_COMMAND} -S ${CONSUMER_DIR} -B ${WORK_DIR}/consumer -G ${GENERATOR}
         -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DCMAKE_BUILD_TYPE=${BUILD_TYPE} -DCMAKE_PREFIX_PATH=${prefix}
         "-DCMAKE_CXX_FLAGS=${FLAGS}" "-DCMAKE_EXE_LINKER_FLAGS=${FLAGS}")
run_step("build the consumer" ${CMAKE_COMMAND} --build ${WORK_DIR}/consumer)
foreach(program consumer consumer_trainer)
  if(EXISTS ${WORK_DIR}/consumer/${program})
    run_step("${program}" ${WORK_DIR}/consumer/${program})
    message(STATUS "${program}: ${last_output}")
  endif()
endforeach()
