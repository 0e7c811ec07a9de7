// psa-eval: per-point semantic predictions of a fine-tuned model (psa-finetune's model.pt), mIoU and per-class
// IoU, the confusion matrix as text and JSON, and SemanticKITTI .label prediction files (docs/finetune.md); with
// --task detection, KITTI AP (R40 and R11) of label_2 prediction files against GT label_2 files (docs/detection.md).
#include <cstdio>
#include <string>
#include <vector>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/det/kitti_ap.hpp"
#include "psa/trainer/seg/seg_eval_run.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Evaluate a fine-tuned segmentation model: mIoU, per-class IoU, confusion matrix, .label predictions.", "psa-eval"};
  psa::cli::CommonOptions common;
  psa::trainer::seg::SegEvalOptions seg;
  std::string task = "segmentation", gt, pred, frames_file;
  std::vector<std::string> classes;
  bool no_labels_out = false;
  app.add_option("--task", task, "segmentation (a model on a dataset) or detection (label_2 predictions against GT)")
      ->check(CLI::IsMember({"segmentation", "detection"}));
  app.add_option("--model", seg.model, "Segmentation model written by psa-finetune (RUN_DIR/model.pt)");
  app.add_option("--dataset", seg.dataset, "Labelled dataset (docs/datasets.md)");
  app.add_option("--gt", gt, "Detection: GT label_2 folder (or the KITTI split folder holding label_2/)");
  app.add_option("--pred", pred, "Detection: prediction label_2 folder (16 fields: with scores)");
  app.add_option("--frames", frames_file, "Detection: ImageSets file of the frames to score (default: every GT file)");
  app.add_option("--classes", classes, "Detection: classes to score (default Car Pedestrian Cyclist)")->delimiter(',');
  app.add_option("--split", seg.split, "val (SemanticKITTI sequence 08), train (00-07, 09, 10) or all")
      ->check(CLI::IsMember({"val", "train", "all"}));
  app.add_option("--sequences", seg.sequences, "Evaluate exactly these sequence numbers (overrides --split)");
  app.add_option("--out", seg.out, "Output folder: metrics.json, confusion.txt (ap.txt), sequences/XX/predictions/*.label")->required();
  app.add_option("--voxel-size", seg.voxel_size, "Voxel edge in metres (0 = 0.1, the fine-tuning default)");
  app.add_option("--max-frames", seg.max_frames, "Evaluate at most this many frames (0 = all)");
  app.add_flag("--no-label-files", no_labels_out, "Skip writing the .label prediction files");
  app.add_option("--device", seg.device, "cpu, cuda or cuda:N");
  app.add_option("--threads", seg.threads, "Compute threads (0 = every CPU available)");
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);

  return psa::cli::run(app, argc, argv, common, [&] {
    if (task == "detection") {
      if (gt.empty() || pred.empty()) throw psa::UsageError("--task detection needs --gt (label_2 folder) and --pred (prediction label_2 folder)");
      psa::trainer::det::KittiEvalParams params;
      if (!classes.empty()) params.classes = classes;
      std::fputs(psa::trainer::det::evaluate_kitti_folders(gt, pred, frames_file, params, seg.out).c_str(), stdout);
      return 0;
    }
    seg.write_labels = !no_labels_out;
    seg.quiet = common.quiet;
    psa::trainer::seg::evaluate_segmentation(seg);
    return 0;
  });
}
