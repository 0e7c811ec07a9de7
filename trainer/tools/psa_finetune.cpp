// psa-finetune: semantic-segmentation fine-tuning of a (pretrained or fresh) MinkUNet with a Linear head on a
// low-label split (docs/finetune.md).
#include <ATen/Context.h>
#include <torch/nn/module.h>

#include <cstdio>
#include <filesystem>
#include <numbers>
#include <string>

#include "psa/trainer/distributed/data_parallel.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/seg/finetune.hpp"
#include "psa/trainer/seg/finetune_config.hpp"
#include "psa/trainer/seg/label_split.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace fs = std::filesystem;
namespace seg = psa::trainer::seg;

int main(int argc, char** argv) {
  CLI::App app{"Fine-tune MinkUNet + Linear head for semantic segmentation on a low-label split (docs/finetune.md).", "psa-finetune"};
  psa::cli::CommonOptions common;
  std::string dataset, pretrained, out, device_name = "cpu";
  double labels_percent = 1.0;
  bool resume = false, print_config = false;
  int threads = 0;
  app.add_option("--dataset", dataset, "Labelled dataset (SemanticKITTI layout, nuScenes, Waymo; docs/datasets.md)")->required();
  app.add_option("--pretrained", pretrained, "MinkUNet checkpoint (psa-train's backbone.pt, or a torch.save state_dict: docs/interop.md) or 'none' for scratch")->required();
  app.add_option("--labels-percent", labels_percent, "Share of labelled frames, (0, 100] (1 and 5 in the paper)");
  app.add_option("--out", out, "Run folder (config.yaml, label_split.txt, log.jsonl, checkpoints/, model.pt)")->required();
  app.add_flag("--resume", resume, "Continue the run in --out from its newest checkpoint");
  app.add_option("--device", device_name, "cpu, cuda or cuda:N");
  app.add_option("--threads", threads, "Compute threads (0 = every CPU available)");
  app.add_flag("--print-config", print_config, "Print the resolved configuration and exit");
  psa::trainer::DistributedOptions distributed;
  psa::trainer::add_distributed_options(app, distributed);
  psa::cli::add_common_options(app, common, /*with_config=*/true, /*with_jobs=*/false);

  return psa::cli::run(app, argc, argv, common, [&] {
    psa::trainer::keep_freed_memory_for_reuse();
    seg::FinetuneConfig cfg;
    psa::config::Params params = cfg.params();
    params.apply(common.config_tree());
    cfg.data.voxel.rounding = psa::trainer::parse_voxel_rounding(cfg.voxel_rounding);
    if (print_config) {
      std::fputs(params.to_yaml().c_str(), stdout);
      return 0;
    }
    cfg.train.validate();
    const c10::Device device = psa::trainer::train::resolve_device(device_name);
    psa::trainer::set_compute_threads(threads);

    // Frames and the label split, before anything is written, so a bad dataset leaves no run folder behind.
    const std::vector<psa::data::FrameRef> all_frames = psa::data::discover_frames(dataset);
    const std::vector<psa::data::FrameRef> train_frames = seg::filter_sequences(all_frames, cfg.train_sequences);
    if (train_frames.empty())
      throw psa::UsageError("no frame of " + dataset + " lies in data.train_sequences (" + std::to_string(all_frames.size()) +
                            " frames found); set data.train_sequences=[] to use all");
    seg::LabelSplitParams split_params;
    split_params.percent = labels_percent;
    split_params.dataset = seg::resolve_learning_map(cfg.learning_map, train_frames);
    split_params.interval = cfg.split_interval;
    const seg::LabelSplit split = seg::select_label_split(train_frames, split_params);
    const psa::data::LearningMap& map = psa::data::learning_map(split_params.dataset);

    seg::SegModelConfig model_config;
    model_config.num_classes = map.num_classes();
    model_config.dataset = split_params.dataset;
    std::string backbone_source = "none";
    if (pretrained == "none") {
      model_config.backbone = psa::trainer::minkunet_variant(cfg.model_variant);
    } else {
      model_config.backbone = psa::trainer::read_checkpoint_config(pretrained);
      const psa::FileIdentity id = psa::file_identity(pretrained);
      backbone_source = pretrained + " (" + std::to_string(id.size) + " bytes, xxh3 " + psa::to_hex(id.hash) + ")";
    }
    if (model_config.backbone.in_channels != psa::trainer::Voxelization::kFeatureCount)
      throw psa::UsageError("backbone takes " + std::to_string(model_config.backbone.in_channels) + " input channels, the data gives " +
                            std::to_string(psa::trainer::Voxelization::kFeatureCount) + " (x, y, z, intensity)");

    // The resolved configuration plus everything else that decides the run; its hash guards --resume.
    std::string resolved = params.to_yaml();
    resolved += "# run\ndataset: " + fs::absolute(dataset).lexically_normal().string() + "\npretrained: " + backbone_source +
                "\nlabels_percent: " + std::to_string(labels_percent) + "\nlearning_map_resolved: " + split_params.dataset +
                "\nbackbone: \"" + model_config.backbone.describe() + "\"\nnum_classes: " + std::to_string(model_config.num_classes) + "\n";
    const std::uint64_t config_hash = psa::hash64(resolved);

    // Data parallelism as in psa-train (docs/distributed.md): rank 0 alone writes the run folder.
    psa::trainer::DataParallel data_parallel(psa::trainer::resolve_distributed_options(distributed));
    const bool writer = data_parallel.is_writer();
    psa::trainer::train::RunDirectory run(out, {resume, writer});
    if (const auto stored = run.stored_config(); stored && *stored != resolved)
      throw psa::UsageError("the run in " + out + " was started with another configuration (compare its config.yaml); "
                            "use a new --out or the same options");
    run.write_config(resolved);
    const std::string split_text = seg::label_split_text(train_frames, split, split_params);
    if (writer) psa::write_file_atomic(run.export_file("label_split.txt"), split_text);
    psa::log::info("label split: " + std::to_string(split.frames.size()) + " of " + std::to_string(train_frames.size()) +
                   " frames (interval " + std::to_string(split.interval) + " in each sequence, " + split_params.dataset + ", " +
                   std::to_string(labels_percent) + " %), written to " + run.export_file("label_split.txt").string());
    if (!common.quiet && writer) {
      std::printf("label split: %zu frames, interval %d:", split.frames.size(), split.interval);
      for (std::size_t i = 0; i < split.frames.size() && i < 20; ++i) std::printf(" %s", train_frames[split.frames[i]].id.c_str());
      std::printf("%s\n", split.frames.size() > 20 ? " ..." : "");
    }

    at::manual_seed(cfg.train.seed);  // head initialisation (and any backbone built from scratch)
    seg::SegModel model(model_config);
    if (pretrained != "none") {
      seg::load_pretrained_backbone(*model, pretrained);
      psa::log::info("backbone from " + backbone_source + ": " + model_config.backbone.describe());
    } else {
      psa::log::info("backbone from scratch: " + model_config.backbone.describe());
    }
    model->to(device);

    seg::FinetuneInputs inputs;
    for (std::size_t i : split.frames) inputs.frames.push_back(train_frames[i]);
    inputs.map = &map;
    inputs.data = cfg.data;
    inputs.loss = cfg.loss;
    inputs.loss.ignore_index = map.ignore_id();
    inputs.train = cfg.train;
    inputs.config_hash = config_hash;
    inputs.quiet = common.quiet;
    seg::FinetuneHooks hooks;
    hooks.model_ready = [&](seg::SegModelImpl& m) { data_parallel.model_ready(m, m.parameters()); };
    hooks.before_backward = [&] { data_parallel.before_backward(); };
    hooks.after_backward = [&] { data_parallel.after_backward(); };
    const seg::FinetuneResult result =
        seg::run_finetune(*model, run, inputs, device, resume, data_parallel.collectives(), hooks);
    psa::log::info("fine-tuned " + std::to_string(result.steps) + " steps" +
                   (result.resumed_from >= 0 ? " (resumed at " + std::to_string(result.resumed_from) + ")" : std::string()) +
                   "; model in " + run.export_file("model.pt").string());
    return 0;
  });
}
