# Fault injection (SIGKILL mid-batch, unwritable and full output, corrupted caches) and determinism tests of the
# batch tools, on small generated datasets (docs/reliability.md). Kept to a few seconds each on 2 cores.
add_library(psa_reliability_env STATIC reliability_env.cpp)
target_link_libraries(psa_reliability_env PUBLIC psa_data psa_common psa_test_support)

psa_add_test(test_kill_resume SOURCES test_kill_resume.cpp LIBS psa_reliability_env nlohmann_json::nlohmann_json)
psa_add_test(test_output_faults SOURCES test_output_faults.cpp LIBS psa_reliability_env nlohmann_json::nlohmann_json)
psa_add_test(test_determinism SOURCES test_determinism.cpp LIBS psa_reliability_env)
foreach(t test_kill_resume test_output_faults test_determinism)
  add_dependencies(${t} psa-cluster psa-fitboxes)
endforeach()

# psa-train's share (kill and resume, run-to-run and worker-count determinism) needs the trainer.
if(TARGET psa_trainer AND TARGET psa-train)
  psa_add_torch_test(test_train_faults SOURCES test_train_faults.cpp LIBS psa_reliability_env psa_trainer)
  add_dependencies(test_train_faults psa-train psa-synth psa-cluster psa-fitboxes)
  # About 80-120 s, the longest test: a high cost makes ctest -j start it first instead of last.
  set_tests_properties(test_train_faults PROPERTIES COST 1000)
endif()
