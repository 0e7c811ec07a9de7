# psa-train: building blocks (schedule, optimiser, clipping, run folder, log, training state), the configuration,
# and end-to-end runs of the built tools on a tiny synthetic dataset.
psa_add_torch_test(test_train_blocks SOURCES test_lr_schedule.cpp test_optimizer.cpp test_run_directory.cpp test_jsonl_log.cpp
  test_training_state.cpp LIBS psa_trainer)
psa_add_torch_test(test_train_config SOURCES test_pretrain_config.cpp LIBS psa_trainer)
target_compile_definitions(test_train_config PRIVATE PSA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
psa_add_torch_test(test_train_e2e SOURCES test_train_e2e.cpp LIBS psa_trainer)
target_compile_definitions(test_train_e2e PRIVATE PSA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The end-to-end test runs these tools.
foreach(tool psa-train psa-synth psa-cluster psa-fitboxes)
  if(TARGET ${tool})
    add_dependencies(test_train_e2e ${tool})
  endif()
endforeach()
if(TARGET psa-plot-log)
  add_dependencies(test_train_e2e psa-plot-log)
endif()
# The plot tool's pieces live in psa_viz (OpenCV), not in psa_trainer: a plain (non-torch) test.
if(TARGET psa_viz)
  psa_add_test(test_plot_log SOURCES test_plot_log.cpp LIBS psa_viz)
endif()
