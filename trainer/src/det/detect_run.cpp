#include "psa/trainer/det/detect_run.hpp"

#include <ATen/Context.h>

#include <cstdio>
#include <filesystem>

#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/data/frame.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/det/detect_train.hpp"
#include "psa/trainer/distributed/data_parallel.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace psa::trainer::det {
namespace fs = std::filesystem;
namespace {

// The resolved configuration plus everything else that decides the run; its hash guards --resume.
std::string run_description(const DetectTrainOptions& o, const config::Params& params, const DetectConfig& cfg) {
  std::string resolved = params.to_yaml();
  resolved += "# run\ndataset: " + fs::absolute(o.dataset).lexically_normal().string() + "\nframes: " + o.frames_file +
              "\npretrained: " +
              (o.pretrained == "none" ? o.pretrained
                                      : o.pretrained + " (xxh3 " + to_hex(file_identity(o.pretrained).hash) + ")") +
              "\nbackbone_resolved: \"" + cfg.model.backbone.describe() + "\"\n";
  return resolved;
}

// What both jobs do first: memory reuse, the configuration (defaults, then --config files and --set) into the
// cfg that params is bound to, and the compute device and threads.
c10::Device start_job(const DetectJobOptions& o, DetectConfig& cfg, const config::Params& params) {
  keep_freed_memory_for_reuse();
  params.apply(o.config);
  cfg.resolve();
  const c10::Device device = train::resolve_device(o.device);
  set_compute_threads(o.threads);
  return device;
}

}  // namespace

void predict_detections(const DetectPredictOptions& o) {
  DetectConfig cfg;
  const config::Params params = cfg.params();  // bound to cfg's fields
  const c10::Device device = start_job(o, cfg, params);
  DetectionModel model = load_detection_model(o.model);
  model->to(device);
  cfg.model = model->config();
  cfg.resolve();
  const auto frames = discover_detection_frames(o.dataset, o.frames_file, /*need_labels=*/false);
  Progress progress("psa-detect", frames.size(), progress_mode_for(o.quiet));
  for (const DetectionFrame& f : frames) {
    const data::KittiCalib calib = data::read_kitti_calib(f.calib);
    const DetectionSample sample =
        make_detection_sample(data::read_frame(f.ref).cloud, {}, cfg.sample, cfg.augment, nullptr);
    data::write_kitti_label(fs::path(o.out) / (f.ref.points.stem().string() + ".txt"),
                            predict_objects(*model, sample, calib, cfg.predict, device));
    progress.advance();
  }
  progress.finish();
  log::info("wrote " + std::to_string(frames.size()) + " prediction files to " + o.out);
}

void train_detector(const DetectTrainOptions& o) {
  DetectConfig cfg;
  const config::Params params = cfg.params();  // bound to cfg's fields
  const c10::Device device = start_job(o, cfg, params);
  cfg.model.backbone = o.pretrained == "none" ? minkunet_variant(cfg.backbone) : read_checkpoint_config(o.pretrained);
  const std::string resolved = run_description(o, params, cfg);
  if (o.print_config) {
    std::fputs(resolved.c_str(), stdout);
    return;
  }
  const auto frames = discover_detection_frames(o.dataset, o.frames_file, /*need_labels=*/true);
  // Data parallelism as in psa-train and psa-finetune (docs/distributed.md): rank 0 alone writes the run folder.
  // The losses are normalised over every rank's frames, so the gradients are summed, not averaged.
  DataParallelParams parallel_params;
  parallel_params.gradients.reduction = GradientReduction::sum;
  DataParallel data_parallel(resolve_distributed_options(o.distributed), parallel_params);
  train::RunDirectory run(o.out, {o.resume, data_parallel.is_writer()});
  if (const auto stored = run.stored_config(); stored && *stored != resolved)
    throw UsageError("the run in " + o.out + " was started with another configuration (compare its config.yaml); use a new --out");
  run.write_config(resolved);
  at::manual_seed(cfg.train.seed);
  DetectionModel model(cfg.model);
  if (o.pretrained != "none") load_pretrained_backbone(*model, o.pretrained);
  model->to(device);
  DetectHooks hooks;
  hooks.model_ready = [&](DetectionModelImpl& m) { data_parallel.model_ready(m, m.parameters()); };
  hooks.before_backward = [&] { data_parallel.before_backward(); };
  hooks.after_backward = [&] { data_parallel.after_backward(); };
  const auto result = run_detection_training(*model, run, frames, cfg, hash64(resolved), device, o.resume, o.quiet,
                                             data_parallel.collectives(), hooks);
  log::info("trained " + std::to_string(result.steps) + " steps" +
            (result.resumed_from >= 0 ? " (resumed at " + std::to_string(result.resumed_from) + ")" : std::string()) +
            "; model in " + run.export_file("model.pt").string());
}

}  // namespace psa::trainer::det
