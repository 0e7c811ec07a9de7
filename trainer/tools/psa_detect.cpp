// psa-detect: 3-D object detection on the MinkUNet backbone (docs/detection.md).
//   psa-detect train   --dataset KITTI/training [--frames ImageSets/train.txt] --out RUN [--pretrained backbone.pt]
//   psa-detect predict --model RUN/model.pt --dataset KITTI/training [--frames ImageSets/val.txt] --out PRED
// Predictions are label_2 files with scores, which psa-eval --task detection scores.
#include "psa/common/cli.hpp"
#include "psa/trainer/det/detect_run.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"

namespace det = psa::trainer::det;

int main(int argc, char** argv) {
  CLI::App app{"3-D object detection on the MinkUNet backbone: train on the KITTI object layout, predict label_2 files.", "psa-detect"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, /*with_config=*/true, /*with_jobs=*/false);
  det::DetectTrainOptions t;
  det::DetectPredictOptions p;
  CLI::App* train = app.add_subcommand("train", "Train a detector; writes RUN/config.yaml, log.jsonl, checkpoints/, model.pt");
  CLI::App* predict = app.add_subcommand("predict", "Write label_2 predictions (with scores) of a trained model");
  app.require_subcommand(1);

  for (auto [sub, o] : {std::pair<CLI::App*, det::DetectJobOptions*>{train, &t}, {predict, &p}}) {
    sub->add_option("--dataset", o->dataset, "KITTI-layout split folder (velodyne/, label_2/, calib/)")->required();
    sub->add_option("--frames", o->frames_file, "ImageSets file of the frames to use (default: every frame)");
    sub->add_option("--device", o->device, "cpu, cuda or cuda:N");
    sub->add_option("--threads", o->threads, "Compute threads (0 = every CPU available)");
    sub->fallthrough();  // --config, --set, -q and the other common options may follow the sub-command
  }
  train->add_option("--out", t.out, "Run folder")->required();
  train->add_option("--pretrained", t.pretrained, "psa-train backbone.pt (or a torch.save state_dict, docs/interop.md) to start the backbone from, or none (random init)");
  train->add_flag("--resume", t.resume, "Continue the run in --out from its newest checkpoint");
  train->add_flag("--print-config", t.print_config, "Print the resolved configuration and exit");
  psa::trainer::add_distributed_options(*train, t.distributed);
  predict->add_option("--model", p.model, "A trained detector (RUN/model.pt)")->required();
  predict->add_option("--out", p.out, "Folder for the label_2 prediction files")->required();

  return psa::cli::run(app, argc, argv, common, [&] {
    det::DetectJobOptions& job = predict->parsed() ? static_cast<det::DetectJobOptions&>(p) : t;
    job.quiet = common.quiet;
    job.config = common.config_tree();
    if (predict->parsed())
      det::predict_detections(p);
    else
      det::train_detector(t);
    return 0;
  });
}
