# Data-parallel runtime (docs/distributed.md). The c10d NCCL backend exists only in CUDA builds of libtorch, and
# its header needs nccl.h (not shipped in every libtorch download): compiled in when both are there, else
# --backend nccl is a clear usage error.
if(TORCH_CUDA_LIBRARIES)
  find_path(PSA_NCCL_INCLUDE_DIR nccl.h HINTS $ENV{NCCL_HOME}/include ${CUDA_TOOLKIT_ROOT_DIR}/include ${TORCH_INSTALL_PREFIX}/include)
  if(PSA_NCCL_INCLUDE_DIR)
    target_compile_definitions(psa_trainer PRIVATE PSA_HAVE_NCCL)
    target_include_directories(psa_trainer SYSTEM PRIVATE ${PSA_NCCL_INCLUDE_DIR})
    message(STATUS "distributed: NCCL backend on (${PSA_NCCL_INCLUDE_DIR}/nccl.h)")
  else()
    message(STATUS "distributed: CUDA libtorch but no nccl.h (set NCCL_HOME): --backend nccl is off, gloo only")
  endif()
endif()

