# Data-parallel runtime: options, c10d collectives (2 forked ranks over a FileStore), gradient bucketing,
# synchronised batch norm, the 2 ranks x B == 1 rank x 2B training equivalence, the local launcher (TCPStore
# through the environment) and the CUDA engine checks. One binary (one libtorch start-up).
psa_add_torch_test(test_trainer_distributed
  SOURCES test_distributed_options.cpp test_collectives.cpp test_data_parallel_equivalence.cpp test_cuda_engine.cpp
          test_launch_local.cpp
  LIBS psa_trainer)
target_compile_definitions(test_trainer_distributed PRIVATE PSA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
