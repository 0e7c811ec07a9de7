# psa-plot-seg: confusion-matrix and BEV prediction PNGs (docs/finetune.md). OpenCV only through psa_viz.
add_executable(psa-plot-seg ${CMAKE_CURRENT_LIST_DIR}/psa_plot_seg.cpp)
target_link_libraries(psa-plot-seg PRIVATE psa_viz)
psa_install_tools(psa-plot-seg)
