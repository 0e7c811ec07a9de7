// psa-probe: the linear probe of a frozen backbone (docs/probe.md). Features of psa-train's backbone.pt (or of a
// random-init backbone of a named variant) are computed once per frame; a linear classifier is trained on the
// training frames' voxels and evaluated on every point of the test frames: mIoU, per-class IoU, confusion matrix.
// The experiment is seg::run_linear_probe_experiment.
#include "psa/common/cli.hpp"
#include "psa/trainer/seg/probe_run.hpp"

namespace seg = psa::trainer::seg;

int main(int argc, char** argv) {
  CLI::App app{"Linear probe of a frozen backbone: per-voxel features, a trained linear classifier, mIoU on test frames (docs/probe.md).",
               "psa-probe"};
  psa::cli::CommonOptions common;
  seg::ProbeRunOptions o;
  app.add_option("--backbone", o.backbone_file, "MinkUNet checkpoint (psa-train's backbone.pt), psa-finetune's model.pt (its backbone), or 'none' for a random-init backbone")->required();
  app.add_option("--variant", o.variant, "Backbone variant for --backbone none (reference, minkunet14, cpu, tiny)");
  app.add_option("--init-seed", o.init_seed, "Seed of the random initialisation for --backbone none");
  app.add_option("--train", o.train_dataset, "Labelled dataset the probe is trained on")->required();
  app.add_option("--train-sequences", o.train_sequences, "Only these sequences of --train (default: all)");
  app.add_option("--labels-percent", o.labels_percent, "Share of --train's frames used, by psa-finetune's interval rule (default 100)");
  app.add_option("--test", o.test_dataset, "Labelled dataset the probe is evaluated on (every point)")->required();
  app.add_option("--test-sequences", o.test_sequences, "Only these sequences of --test (default: all)");
  app.add_option("--out", o.out, "Output folder: metrics.json, confusion.txt")->required();
  app.add_option("--norm", o.norm, "Batch norm during feature extraction: frame (each frame's statistics, default) or stored")
      ->check(CLI::IsMember({"frame", "stored"}));
  app.add_option("--learning-map", o.learning_map, "semantickitti, nuscenes, waymo or auto (from the frame format)")
      ->check(CLI::IsMember({"auto", "semantickitti", "nuscenes", "waymo"}));
  app.add_option("--voxel-size", o.voxel_size, "Voxel edge in metres (0.1, the fine-tuning default)");
  app.add_option("--epochs", o.probe.epochs, "Passes of Adam over the training voxels");
  app.add_option("--lr", o.probe.lr, "Adam learning rate");
  app.add_option("--batch", o.probe.batch_size, "Voxels per optimiser step");
  app.add_option("--weight-decay", o.probe.weight_decay, "L2 penalty on the probe weights");
  app.add_option("--max-train-voxels", o.probe.max_voxels_per_frame, "Training voxels drawn per frame (0 = all)");
  app.add_flag("--class-balanced", o.probe.class_balanced, "Weight the loss by 1 / sqrt(class frequency)");
  app.add_option("--seed", o.probe.seed, "Voxel sampling and batch order of the probe");
  app.add_option("--device", o.device, "cpu, cuda or cuda:N (feature extraction and probe)");
  app.add_option("--threads", o.threads, "Compute threads (0 = every CPU available)");
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);

  return psa::cli::run(app, argc, argv, common, [&] {
    o.quiet = common.quiet;
    seg::run_linear_probe_experiment(o);
    return 0;
  });
}
