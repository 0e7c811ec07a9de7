// psa-plot-seg: PNG pictures of segmentation results (docs/finetune.md): the confusion matrix of psa-eval's
// metrics.json, or a bird's-eye view of one frame's ground truth, prediction and errors.
#include <cstdio>
#include <filesystem>
#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/viz/bev_view.hpp"
#include "psa/viz/seg/seg_plots.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{"Render segmentation results as PNG: --confusion metrics.json, or --points/--labels/--predictions for a BEV.", "psa-plot-seg"};
  psa::cli::CommonOptions common;
  std::string confusion, points, labels, predictions, out, map_name = "semantickitti", title;
  psa::viz::seg::ConfusionPlotParams cm_params;
  psa::viz::seg::SegBevParams bev_params;
  bool raw_counts = false;
  app.add_option("--confusion", confusion, "psa-eval metrics.json to draw as a confusion matrix");
  app.add_option("--points", points, "Point file of one frame (KITTI .bin, nuScenes .pcd.bin, Waymo .npy)");
  app.add_option("--labels", labels, "Its ground-truth label file (raw ids, e.g. SemanticKITTI .label)");
  app.add_option("--predictions", predictions, "Its prediction .label file (psa-eval output)");
  app.add_option("--map", map_name, "Learning map of the label ids: semantickitti, nuscenes or waymo");
  app.add_option("--out", out, "PNG file to write")->required();
  app.add_option("--title", title, "Text drawn in the picture");
  app.add_option("--cell", cm_params.cell_px, "Confusion-matrix cell size, pixels");
  app.add_flag("--raw-counts", raw_counts, "Colour cells by log count instead of the row share");
  app.add_option("--range", bev_params.view.range_m, "BEV half-width, metres");
  app.add_option("--pixels-per-metre", bev_params.view.pixels_per_metre, "BEV resolution");
  app.add_option("--point-radius", bev_params.view.point_radius_px, "BEV point radius in pixels (0 = single pixels)");
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);

  return psa::cli::run(app, argc, argv, common, [&] {
    const bool bev = !points.empty() || !labels.empty() || !predictions.empty();
    if (confusion.empty() == !bev) throw psa::UsageError("give either --confusion, or --points with --labels and --predictions");
    psa::viz::Image image;
    if (!confusion.empty()) {
      cm_params.title = title;
      cm_params.normalise_rows = !raw_counts;
      const auto data = psa::viz::seg::parse_confusion_json(psa::read_file(confusion), confusion);
      image = psa::viz::seg::render_confusion(data, cm_params);
    } else {
      if (points.empty() || labels.empty() || predictions.empty())
        throw psa::UsageError("a BEV needs --points, --labels and --predictions");
      const psa::data::LearningMap& map = psa::data::learning_map(map_name);
      psa::data::FrameRef gt_ref;
      gt_ref.points = points;
      gt_ref.labels = labels;
      const psa::data::Frame gt = psa::data::read_frame(gt_ref);
      psa::data::FrameRef pred_ref = gt_ref;
      pred_ref.labels = predictions;
      const psa::data::Frame pred = psa::data::read_frame(pred_ref);
      if (!gt.has_labels() || !pred.has_labels()) throw psa::Error("could not read labels for " + points, {points, ""});
      bev_params.view.title = title;
      image = psa::viz::seg::render_seg_bev(gt.cloud, map.map_all(gt.labels->semantic), map.map_all(pred.labels->semantic),
                                            map.class_names(), map.ignore_id(), bev_params);
    }
    psa::viz::write_png(out, image);
    psa::log::info("wrote " + out + " (" + std::to_string(image.width) + " x " + std::to_string(image.height) + ")");
    return 0;
  });
}
