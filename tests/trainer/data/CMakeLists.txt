# Pretraining data loader tests (docs/training.md): one binary, one CTest entry (libtorch start-up cost).
psa_add_torch_test(test_trainer_data
  SOURCES pretrain_test_data.cpp test_pretrain_params.cpp test_pretrain_dataset.cpp test_pretrain_collate.cpp
          test_pretrain_loader.cpp test_pretrain_tools.cpp
  LIBS psa_trainer)

# Load-time benchmark (a plain program, never run as a test).
add_executable(bench_pretrain_data bench_pretrain_data.cpp)
target_link_libraries(bench_pretrain_data PRIVATE psa_trainer)
