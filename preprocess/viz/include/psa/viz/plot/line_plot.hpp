#pragma once
// Line plots of training curves (loss vs step, lr, per-step timings) as images, for psa-plot-log. Axes get
// rounded tick values; non-finite samples are left out, so a diverged step leaves a gap instead of a broken axis.
#include <string>
#include <vector>

#include "psa/viz/bev_view.hpp"

namespace psa::viz {

struct LineSeries {
  std::string name;       // legend text
  std::vector<double> x;  // sample positions (e.g. steps), same length as y
  std::vector<double> y;  // values
};

struct LinePlotParams {
  int width = 960;            // image width, px
  int height = 540;           // image height, px
  std::string title;          // drawn above the plot area; empty = none
  std::string x_label = "step";  // axis caption below the x axis
  bool log_y = false;         // logarithmic y axis (non-positive values are left out)
  double smoothing = 0;       // exponential moving average weight of the previous value in [0, 1); 0 = raw

  void validate() const;  // psa::UsageError naming the offending value
};

// Renders the series into one image (one colour per series, legend top-right). psa::Error when an x/y pair of
// lengths differs (naming the series and both sizes); an empty series list or series without finite samples
// give an empty plot with its axes.
Image render_line_plot(const std::vector<LineSeries>& series, const LinePlotParams& params);

// The series with the exponential moving average `weight` applied (weight 0 returns it unchanged).
LineSeries smooth_series(const LineSeries& series, double weight);

}  // namespace psa::viz
