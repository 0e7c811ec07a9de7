# psa_viz: bird's-eye PNG rendering of frames, clusters and boxes (psa-view). OpenCV stays private, so no
# OpenCV header reaches the users of this library.
add_library(psa_viz STATIC
  src/bev_view.cpp
  src/plot/line_plot.cpp
  src/plot/training_log.cpp
  src/seg/seg_plots.cpp
)
psa_public_headers(psa_viz ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_viz)
target_link_libraries(psa_viz PUBLIC psa_common psa_data PRIVATE psa::opencv)

# Plot tools (loss curves, confusion matrices), one .cmake fragment each.
foreach(fragment plot_log plot_seg)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tools/${fragment}.cmake)
endforeach()
