#pragma once
// Pictures of semantic-segmentation results for psa-plot-seg: the confusion matrix written by psa-eval
// (metrics.json) as a heat map, and a bird's-eye view of one frame's ground truth next to the prediction and the
// per-point errors. OpenCV stays inside psa_viz; the trainer never links it.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "psa/common/point_cloud.hpp"
#include "psa/viz/bev_view.hpp"

namespace psa::viz::seg {

// What psa-plot-seg needs from psa-eval's metrics.json.
struct ConfusionData {
  std::vector<std::string> classes;                 // class names, training-id order
  int ignore_class = -1;                            // not drawn (its row is always empty); -1 = none
  std::vector<std::vector<std::uint64_t>> matrix;   // [ground truth][prediction] point counts
  std::vector<double> iou;                          // per class, NaN where metrics.json has null
  double miou = 0;                                  // NaN when null
};

// Parses metrics.json text; `source` names it in errors. Throws psa::Error for malformed JSON, missing keys or a
// matrix that is not classes x classes.
ConfusionData parse_confusion_json(std::string_view json, const std::string& source);

struct ConfusionPlotParams {
  int cell_px = 26;            // side of one matrix cell, pixels
  bool normalise_rows = true;  // colour = share of the row (recall view); false = log of the raw count
  bool skip_ignore = true;     // leave the ignore class's row and column out
  std::string title;           // drawn above the matrix; empty = "mIoU xx.x %"
};

// Heat map with class names on both axes, the per-row share in each cell, and per-class IoU beside each row.
Image render_confusion(const ConfusionData& data, const ConfusionPlotParams& params);

struct SegBevParams {
  BevViewParams view;          // extent, resolution, centre, point size (bev_view.hpp)
  int legend_width_px = 170;   // class legend to the right of the panels; 0 = none
};

// Three panels side by side: ground truth, prediction, and errors (correct green, wrong red, ignored dark grey),
// points coloured by training id. `ground_truth` and `prediction` must match the cloud (psa::Error with the
// numbers); ids >= class_names.size() are errors. Non-finite points are skipped.
Image render_seg_bev(const PointCloud& cloud, std::span<const std::uint16_t> ground_truth, std::span<const std::uint16_t> prediction,
                     const std::vector<std::string>& class_names, int ignore_class, const SegBevParams& params);

// The colour of a training id (a fixed palette; the ignore class is dark grey).
std::array<std::uint8_t, 3> class_colour_bgr(int train_id, int ignore_class);

}  // namespace psa::viz::seg
