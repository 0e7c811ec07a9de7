# psa-plot-seg: confusion-matrix parsing and rendering, the segmentation BEV, and the tool end to end.
psa_add_test(test_plot_seg SOURCES test_plot_seg.cpp LIBS psa_viz)
if(TARGET psa-plot-seg)
  add_dependencies(test_plot_seg psa-plot-seg)
endif()
