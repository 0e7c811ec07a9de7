# psa-finetune (semantic-segmentation fine-tuning) and psa-eval (mIoU, confusion matrix, .label predictions);
# docs/finetune.md.
add_executable(psa-finetune ${CMAKE_CURRENT_LIST_DIR}/psa_finetune.cpp)
target_link_libraries(psa-finetune PRIVATE psa_trainer)
add_executable(psa-eval ${CMAKE_CURRENT_LIST_DIR}/psa_eval.cpp)
target_link_libraries(psa-eval PRIVATE psa_trainer)
add_executable(bench_finetune_step ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_finetune_step.cpp)
target_link_libraries(bench_finetune_step PRIVATE psa_trainer)
add_executable(psa-probe ${CMAKE_CURRENT_LIST_DIR}/psa_probe.cpp)
target_link_libraries(psa-probe PRIVATE psa_trainer)
psa_install_tools(psa-finetune psa-eval psa-probe)
