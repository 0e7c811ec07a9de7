# psa_trainer: the sparse-convolution engine (coordinates, kernel maps, operators with autograd) and MinkUNet on
# libtorch. It links libtorch, psa_common, psa_data and psa_augment (none of which uses PCL, CGAL or OpenCV), so the
# same sources build against a CUDA libtorch. Torch headers are expensive (6-20 s per TU), so most TUs include single ATen operator headers and
# only the autograd/module TUs pull in the heavy ones.
file(GLOB_RECURSE PSA_TRAINER_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(psa_trainer STATIC ${PSA_TRAINER_SOURCES})
psa_public_headers(psa_trainer ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_trainer)
# psa_data (frame readers) and psa_augment (views) carry no PCL/CGAL/OpenCV either, so the trainer stays buildable
# against a CUDA libtorch with only Eigen, yaml-cpp and nlohmann-json besides.
target_link_libraries(psa_trainer PUBLIC psa_common psa_data psa_augment torch)
# at::parallel_for is a header template whose OpenMP body is only compiled in when _OPENMP is defined: without
# -fopenmp every parallel loop of ours (convolution tasks, kernel-map lookups, pooling) silently ran on one
# thread, while libtorch's own operators used both cores. libtorch links libgomp, so this is the same runtime.
find_package(OpenMP REQUIRED COMPONENTS CXX)
target_link_libraries(psa_trainer PUBLIC OpenMP::OpenMP_CXX)

# Benchmarks are plain programs printing numbers; they never run as tests.
add_executable(bench_sparse_conv bench/bench_sparse_conv.cpp)
target_link_libraries(bench_sparse_conv PRIVATE psa_trainer)

# Tool main()s and their benchmarks, one .cmake fragment per area.
foreach(fragment pretrain finetune detect distributed interop)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tools/${fragment}.cmake OPTIONAL)
endforeach()
