# psa_trainer: the sparse-convolution engine (coordinates, kernel maps, operators with autograd) and MinkUNet on
# libtorch. It links only libtorch and psa_common (no PCL, CGAL or OpenCV), so the same sources build against a
# CUDA libtorch. Torch headers are expensive (6-20 s per TU), so most TUs include single ATen operator headers and
# only the autograd/module TUs pull in the heavy ones.
file(GLOB PSA_TRAINER_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(psa_trainer STATIC ${PSA_TRAINER_SOURCES})
target_include_directories(psa_trainer PUBLIC include)
target_link_libraries(psa_trainer PUBLIC psa_common torch)

# Benchmarks are plain programs printing numbers; they never run as tests.
add_executable(bench_sparse_conv bench/bench_sparse_conv.cpp)
target_link_libraries(bench_sparse_conv PRIVATE psa_trainer)
