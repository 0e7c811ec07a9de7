# psa-train (pretraining) and its per-step benchmark. Included by trainer/CMakeLists.txt.
add_executable(psa-train ${CMAKE_CURRENT_SOURCE_DIR}/tools/psa_train.cpp)
target_link_libraries(psa-train PRIVATE psa_trainer)

add_executable(bench_pretrain_step ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_pretrain_step.cpp)
target_link_libraries(bench_pretrain_step PRIVATE psa_trainer)
psa_install_tools(psa-train)
