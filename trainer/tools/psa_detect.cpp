// psa-detect: 3-D object detection on the MinkUNet backbone (docs/detection.md).
//   psa-detect train   --dataset KITTI/training [--frames ImageSets/train.txt] --out RUN [--pretrained backbone.pt]
//   psa-detect predict --model RUN/model.pt --dataset KITTI/training [--frames ImageSets/val.txt] --out PRED
// Predictions are label_2 files with scores, which psa-eval --task detection scores.
#include <cstdio>
#include <filesystem>
#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/data/frame.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/det/detect_train.hpp"
#include "psa/trainer/distributed/data_parallel.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"

namespace fs = std::filesystem;
namespace det = psa::trainer::det;

int main(int argc, char** argv) {
  CLI::App app{"3-D object detection on the MinkUNet backbone: train on the KITTI object layout, predict label_2 files.", "psa-detect"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, /*with_config=*/true, /*with_jobs=*/false);
  std::string dataset, frames_file, out, pretrained = "none", model_file, device_name = "cpu";
  int threads = 0;
  bool resume = false, print_config = false;
  CLI::App* train = app.add_subcommand("train", "Train a detector; writes RUN/config.yaml, log.jsonl, checkpoints/, model.pt");
  CLI::App* predict = app.add_subcommand("predict", "Write label_2 predictions (with scores) of a trained model");
  app.require_subcommand(1);

  for (CLI::App* sub : {train, predict}) {
    sub->add_option("--dataset", dataset, "KITTI-layout split folder (velodyne/, label_2/, calib/)")->required();
    sub->add_option("--frames", frames_file, "ImageSets file of the frames to use (default: every frame)");
    sub->add_option("--device", device_name, "cpu, cuda or cuda:N");
    sub->add_option("--threads", threads, "Compute threads (0 = every CPU available)");
    sub->fallthrough();  // --config, --set, -q and the other common options may follow the sub-command
  }
  train->add_option("--out", out, "Run folder")->required();
  train->add_option("--pretrained", pretrained, "psa-train backbone.pt (or a torch.save state_dict, docs/interop.md) to start the backbone from, or none (random init)");
  train->add_flag("--resume", resume, "Continue the run in --out from its newest checkpoint");
  train->add_flag("--print-config", print_config, "Print the resolved configuration and exit");
  psa::trainer::DistributedOptions distributed;
  psa::trainer::add_distributed_options(*train, distributed);
  predict->add_option("--model", model_file, "A trained detector (RUN/model.pt)")->required();
  predict->add_option("--out", out, "Folder for the label_2 prediction files")->required();

  return psa::cli::run(app, argc, argv, common, [&] {
    psa::trainer::keep_freed_memory_for_reuse();
    det::DetectConfig cfg;
    psa::config::Params params = cfg.params();
    params.apply(common.config_tree());
    cfg.resolve();
    const c10::Device device = psa::trainer::train::resolve_device(device_name);
    psa::trainer::set_compute_threads(threads);

    if (predict->parsed()) {
      det::DetectionModel model = det::load_detection_model(model_file);
      model->to(device);
      cfg.model = model->config();
      cfg.resolve();
      const auto frames = det::discover_detection_frames(dataset, frames_file, /*need_labels=*/false);
      psa::Progress progress("psa-detect", frames.size(), psa::progress_mode_for(common.quiet));
      for (const det::DetectionFrame& f : frames) {
        const psa::data::KittiCalib calib = psa::data::read_kitti_calib(f.calib);
        const det::DetectionSample sample = det::make_detection_sample(psa::data::read_frame(f.ref).cloud, {}, cfg.sample, cfg.augment, nullptr);
        psa::data::write_kitti_label(fs::path(out) / (f.ref.points.stem().string() + ".txt"), det::predict_objects(*model, sample, calib, cfg.predict, device));
        progress.advance();
      }
      progress.finish();
      psa::log::info("wrote " + std::to_string(frames.size()) + " prediction files to " + out);
      return 0;
    }

    if (pretrained == "none") {
      cfg.model.backbone = psa::trainer::minkunet_variant(cfg.backbone);
    } else {
      cfg.model.backbone = psa::trainer::read_checkpoint_config(pretrained);
    }
    std::string resolved = params.to_yaml();
    resolved += "# run\ndataset: " + fs::absolute(dataset).lexically_normal().string() + "\nframes: " + frames_file + "\npretrained: " +
                (pretrained == "none" ? pretrained : pretrained + " (xxh3 " + psa::to_hex(psa::file_identity(pretrained).hash) + ")") +
                "\nbackbone_resolved: \"" + cfg.model.backbone.describe() + "\"\n";
    if (print_config) {
      std::fputs(resolved.c_str(), stdout);
      return 0;
    }
    const auto frames = det::discover_detection_frames(dataset, frames_file, /*need_labels=*/true);
    // Data parallelism as in psa-train and psa-finetune (docs/distributed.md): rank 0 alone writes the run folder.
    // The losses are normalised over every rank's frames, so the gradients are summed, not averaged.
    psa::trainer::DataParallelParams parallel_params;
    parallel_params.gradients.reduction = psa::trainer::GradientReduction::sum;
    psa::trainer::DataParallel data_parallel(psa::trainer::resolve_distributed_options(distributed), parallel_params);
    psa::trainer::train::RunDirectory run(out, {resume, data_parallel.is_writer()});
    if (const auto stored = run.stored_config(); stored && *stored != resolved)
      throw psa::UsageError("the run in " + out + " was started with another configuration (compare its config.yaml); use a new --out");
    run.write_config(resolved);
    at::manual_seed(cfg.train.seed);
    det::DetectionModel model(cfg.model);
    if (pretrained != "none") det::load_pretrained_backbone(*model, pretrained);
    model->to(device);
    det::DetectHooks hooks;
    hooks.model_ready = [&](det::DetectionModelImpl& m) { data_parallel.model_ready(m, m.parameters()); };
    hooks.before_backward = [&] { data_parallel.before_backward(); };
    hooks.after_backward = [&] { data_parallel.after_backward(); };
    const auto result = det::run_detection_training(*model, run, frames, cfg, psa::hash64(resolved), device, resume, common.quiet,
                                                    data_parallel.collectives(), hooks);
    psa::log::info("trained " + std::to_string(result.steps) + " steps" +
                   (result.resumed_from >= 0 ? " (resumed at " + std::to_string(result.resumed_from) + ")" : std::string()) + "; model in " +
                   run.export_file("model.pt").string());
    return 0;
  });
}
