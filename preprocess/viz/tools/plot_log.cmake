# psa-plot-log: PNG loss/lr/timing curves from a psa-train log.jsonl (docs/training.md). Not part of psa_trainer.
add_executable(psa-plot-log ${CMAKE_CURRENT_LIST_DIR}/psa_plot_log.cpp)
target_link_libraries(psa-plot-log PRIVATE psa_viz nlohmann_json::nlohmann_json)
psa_install_tools(psa-plot-log)
