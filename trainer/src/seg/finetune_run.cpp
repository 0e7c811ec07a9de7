#include "psa/trainer/seg/finetune_run.hpp"

#include <ATen/Context.h>
#include <torch/nn/module.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/distributed/data_parallel.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/seg/finetune.hpp"
#include "psa/trainer/seg/finetune_config.hpp"
#include "psa/trainer/seg/label_split.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace psa::trainer::seg {
namespace fs = std::filesystem;
namespace {

// The training frames and the labelled share of them, chosen before anything is written, so a bad dataset
// leaves no run folder behind.
struct ChosenSplit {
  std::vector<data::FrameRef> train_frames;  // the frames of data.train_sequences
  LabelSplitParams params;
  LabelSplit split;                          // indices into train_frames
};

ChosenSplit choose_split(const FinetuneRunOptions& o, const FinetuneConfig& cfg) {
  ChosenSplit c;
  const std::vector<data::FrameRef> all_frames = data::discover_frames(o.dataset);
  c.train_frames = filter_sequences(all_frames, cfg.train_sequences);
  if (c.train_frames.empty())
    throw UsageError("no frame of " + o.dataset + " lies in data.train_sequences (" + std::to_string(all_frames.size()) +
                     " frames found); set data.train_sequences=[] to use all");
  c.params.percent = o.labels_percent;
  c.params.dataset = resolve_learning_map(cfg.learning_map, c.train_frames);
  c.params.interval = cfg.split_interval;
  c.split = select_label_split(c.train_frames, c.params);
  return c;
}

// The model's shape: the backbone from the checkpoint's own configuration, or the configured variant from scratch.
// backbone_source describes where it came from (path, size and hash), for the run's config and log.
SegModelConfig model_config_for(const FinetuneRunOptions& o, const FinetuneConfig& cfg, const data::LearningMap& map,
                                const std::string& dataset_name, std::string& backbone_source) {
  SegModelConfig model_config;
  model_config.num_classes = map.num_classes();
  model_config.dataset = dataset_name;
  backbone_source = "none";
  if (o.pretrained == "none") {
    model_config.backbone = minkunet_variant(cfg.model_variant);
  } else {
    model_config.backbone = read_checkpoint_config(o.pretrained);
    const FileIdentity id = file_identity(o.pretrained);
    backbone_source = o.pretrained + " (" + std::to_string(id.size) + " bytes, xxh3 " + to_hex(id.hash) + ")";
  }
  if (model_config.backbone.in_channels != Voxelization::kFeatureCount)
    throw UsageError("backbone takes " + std::to_string(model_config.backbone.in_channels) + " input channels, the data gives " +
                     std::to_string(Voxelization::kFeatureCount) + " (x, y, z, intensity)");
  return model_config;
}

// Writes label_split.txt (rank 0) and reports the split in the log and, unless quiet, on stdout.
void record_split(const FinetuneRunOptions& o, const ChosenSplit& c, train::RunDirectory& run, bool writer) {
  const std::string split_text = label_split_text(c.train_frames, c.split, c.params);
  if (writer) write_file_atomic(run.export_file("label_split.txt"), split_text);
  log::info("label split: " + std::to_string(c.split.frames.size()) + " of " + std::to_string(c.train_frames.size()) +
            " frames (interval " + std::to_string(c.split.interval) + " in each sequence, " + c.params.dataset + ", " +
            std::to_string(o.labels_percent) + " %), written to " + run.export_file("label_split.txt").string());
  if (!o.quiet && writer) {
    std::printf("label split: %zu frames, interval %d:", c.split.frames.size(), c.split.interval);
    for (std::size_t i = 0; i < c.split.frames.size() && i < 20; ++i)
      std::printf(" %s", c.train_frames[c.split.frames[i]].id.c_str());
    std::printf("%s\n", c.split.frames.size() > 20 ? " ..." : "");
  }
}

}  // namespace

void run_finetune_job(const FinetuneRunOptions& o) {
  keep_freed_memory_for_reuse();
  FinetuneConfig cfg;
  config::Params params = cfg.params();
  params.apply(o.config);
  cfg.data.voxel.rounding = parse_voxel_rounding(cfg.voxel_rounding);
  if (o.print_config) {
    std::fputs(params.to_yaml().c_str(), stdout);
    return;
  }
  cfg.train.validate();
  const c10::Device device = train::resolve_device(o.device);
  set_compute_threads(o.threads);

  const ChosenSplit chosen = choose_split(o, cfg);
  const data::LearningMap& map = data::learning_map(chosen.params.dataset);
  std::string backbone_source;
  const SegModelConfig model_config = model_config_for(o, cfg, map, chosen.params.dataset, backbone_source);

  // The resolved configuration plus everything else that decides the run; its hash guards --resume.
  std::string resolved = params.to_yaml();
  resolved += "# run\ndataset: " + fs::absolute(o.dataset).lexically_normal().string() + "\npretrained: " + backbone_source +
              "\nlabels_percent: " + std::to_string(o.labels_percent) + "\nlearning_map_resolved: " + chosen.params.dataset +
              "\nbackbone: \"" + model_config.backbone.describe() + "\"\nnum_classes: " + std::to_string(model_config.num_classes) + "\n";

  // Data parallelism as in psa-train (docs/distributed.md): rank 0 alone writes the run folder.
  DataParallel data_parallel(resolve_distributed_options(o.distributed));
  const bool writer = data_parallel.is_writer();
  train::RunDirectory run(o.out, {o.resume, writer});
  if (const auto stored = run.stored_config(); stored && *stored != resolved)
    throw UsageError("the run in " + o.out + " was started with another configuration (compare its config.yaml); "
                     "use a new --out or the same options");
  run.write_config(resolved);
  record_split(o, chosen, run, writer);

  at::manual_seed(cfg.train.seed);  // head initialisation (and any backbone built from scratch)
  SegModel model(model_config);
  if (o.pretrained != "none") {
    load_pretrained_backbone(*model, o.pretrained);
    log::info("backbone from " + backbone_source + ": " + model_config.backbone.describe());
  } else {
    log::info("backbone from scratch: " + model_config.backbone.describe());
  }
  model->to(device);

  FinetuneInputs inputs;
  for (std::size_t i : chosen.split.frames) inputs.frames.push_back(chosen.train_frames[i]);
  inputs.map = &map;
  inputs.data = cfg.data;
  inputs.loss = cfg.loss;
  inputs.loss.ignore_index = map.ignore_id();
  inputs.train = cfg.train;
  inputs.config_hash = hash64(resolved);
  inputs.quiet = o.quiet;
  FinetuneHooks hooks;
  hooks.model_ready = [&](SegModelImpl& m) { data_parallel.model_ready(m, m.parameters()); };
  hooks.before_backward = [&] { data_parallel.before_backward(); };
  hooks.after_backward = [&] { data_parallel.after_backward(); };
  const FinetuneResult result = run_finetune(*model, run, inputs, device, o.resume, data_parallel.collectives(), hooks);
  log::info("fine-tuned " + std::to_string(result.steps) + " steps" +
            (result.resumed_from >= 0 ? " (resumed at " + std::to_string(result.resumed_from) + ")" : std::string()) +
            "; model in " + run.export_file("model.pt").string());
}

}  // namespace psa::trainer::seg
