// psa-probe: the linear probe of a frozen backbone (docs/probe.md). Features of psa-train's backbone.pt (or of a
// random-init backbone of a named variant) are computed once per frame; a linear classifier is trained on the
// training frames' voxels and evaluated on every point of the test frames: mIoU, per-class IoU, confusion matrix.
#include <ATen/ATen.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/seg/confusion_matrix.hpp"
#include "psa/trainer/seg/label_split.hpp"
#include "psa/trainer/seg/linear_probe.hpp"
#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"

namespace fs = std::filesystem;
namespace seg = psa::trainer::seg;

namespace {

std::vector<psa::data::FrameRef> frames_of(const std::string& dataset, const std::vector<int>& sequences, const char* what) {
  const std::vector<psa::data::FrameRef> all = psa::data::discover_frames(dataset);
  std::vector<psa::data::FrameRef> frames = seg::filter_sequences(all, sequences);
  if (frames.empty())
    throw psa::UsageError(std::string("no ") + what + " frame in " + dataset + " (" + std::to_string(all.size()) +
                          " frames found, " + std::to_string(sequences.size()) + " sequences asked for)");
  return frames;
}

seg::SegSample read_sample(const psa::data::FrameRef& ref, const psa::data::LearningMap& map, const seg::SegDataParams& data) {
  try {
    return seg::make_eval_sample(psa::data::read_frame(ref), map, data);
  } catch (const psa::Error& e) {
    throw e.with_context({ref.points.string(), ref.id});
  }
}

// psa-train's backbone.pt, or the backbone inside psa-finetune's model.pt (a supervised reference for the probe).
psa::trainer::MinkUNet load_any_backbone(const std::string& file) {
  try {
    return psa::trainer::load_minkunet(file);
  } catch (const psa::Error& as_checkpoint) {
    try {
      seg::SegModel model = seg::load_seg_model(file);
      return model->backbone();
    } catch (const psa::Error&) {
      throw as_checkpoint;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Linear probe of a frozen backbone: per-voxel features, a trained linear classifier, mIoU on test frames (docs/probe.md).",
               "psa-probe"};
  psa::cli::CommonOptions common;
  std::string backbone_file, variant = "cpu", train_dataset, test_dataset, out, device_name = "cpu", norm_name = "frame";
  std::string learning_map_name = "auto";
  std::vector<int> train_sequences, test_sequences;
  double labels_percent = 100, voxel_size = 0.1;
  int threads = 0;
  std::uint64_t init_seed = 0;
  seg::LinearProbeParams probe_params;
  app.add_option("--backbone", backbone_file, "MinkUNet checkpoint (psa-train's backbone.pt), psa-finetune's model.pt (its backbone), or 'none' for a random-init backbone")->required();
  app.add_option("--variant", variant, "Backbone variant for --backbone none (reference, minkunet14, cpu, tiny)");
  app.add_option("--init-seed", init_seed, "Seed of the random initialisation for --backbone none");
  app.add_option("--train", train_dataset, "Labelled dataset the probe is trained on")->required();
  app.add_option("--train-sequences", train_sequences, "Only these sequences of --train (default: all)");
  app.add_option("--labels-percent", labels_percent, "Share of --train's frames used, by psa-finetune's interval rule (default 100)");
  app.add_option("--test", test_dataset, "Labelled dataset the probe is evaluated on (every point)")->required();
  app.add_option("--test-sequences", test_sequences, "Only these sequences of --test (default: all)");
  app.add_option("--out", out, "Output folder: metrics.json, confusion.txt")->required();
  app.add_option("--norm", norm_name, "Batch norm during feature extraction: frame (each frame's statistics, default) or stored")
      ->check(CLI::IsMember({"frame", "stored"}));
  app.add_option("--learning-map", learning_map_name, "semantickitti, nuscenes, waymo or auto (from the frame format)")
      ->check(CLI::IsMember({"auto", "semantickitti", "nuscenes", "waymo"}));
  app.add_option("--voxel-size", voxel_size, "Voxel edge in metres (0.1, the fine-tuning default)");
  app.add_option("--epochs", probe_params.epochs, "Passes of Adam over the training voxels");
  app.add_option("--lr", probe_params.lr, "Adam learning rate");
  app.add_option("--batch", probe_params.batch_size, "Voxels per optimiser step");
  app.add_option("--weight-decay", probe_params.weight_decay, "L2 penalty on the probe weights");
  app.add_option("--max-train-voxels", probe_params.max_voxels_per_frame, "Training voxels drawn per frame (0 = all)");
  app.add_flag("--class-balanced", probe_params.class_balanced, "Weight the loss by 1 / sqrt(class frequency)");
  app.add_option("--seed", probe_params.seed, "Voxel sampling and batch order of the probe");
  app.add_option("--device", device_name, "cpu, cuda or cuda:N (feature extraction and probe)");
  app.add_option("--threads", threads, "Compute threads (0 = every CPU available)");
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);

  return psa::cli::run(app, argc, argv, common, [&] {
    psa::trainer::keep_freed_memory_for_reuse();
    probe_params.validate();
    if (!(voxel_size > 0)) throw psa::UsageError("--voxel-size must be > 0, got " + std::to_string(voxel_size));
    const seg::ProbeNorm norm = seg::parse_probe_norm(norm_name);
    const c10::Device device = psa::trainer::train::resolve_device(device_name);
    psa::trainer::set_compute_threads(threads);

    // Everything is checked before the (slow) feature pass, so a bad argument costs nothing.
    const std::vector<psa::data::FrameRef> train_all = frames_of(train_dataset, train_sequences, "training");
    const std::vector<psa::data::FrameRef> test_frames = frames_of(test_dataset, test_sequences, "test");
    seg::LabelSplitParams split_params;
    split_params.percent = labels_percent;
    split_params.dataset = seg::resolve_learning_map(learning_map_name, train_all);
    const seg::LabelSplit split = seg::select_label_split(train_all, split_params);
    const psa::data::LearningMap& map = psa::data::learning_map(split_params.dataset);

    psa::trainer::MinkUNet backbone{nullptr};
    std::string backbone_source;
    if (backbone_file == "none") {
      at::manual_seed(init_seed);
      backbone = psa::trainer::MinkUNet(psa::trainer::minkunet_variant(variant));
      backbone_source = "random init (" + variant + ", seed " + std::to_string(init_seed) + ")";
    } else {
      backbone = load_any_backbone(backbone_file);
      const psa::FileIdentity id = psa::file_identity(backbone_file);
      backbone_source = fs::absolute(backbone_file).lexically_normal().string() + " (" + std::to_string(id.size) + " bytes, xxh3 " +
                        psa::to_hex(id.hash) + ")";
    }
    backbone->to(device);
    backbone->eval();
    psa::log::info("probe of " + backbone_source + ": " + backbone->config().describe() + ", norm " + seg::to_string(norm));

    seg::SegDataParams data;
    data.voxel.voxel_size = voxel_size;

    // Training features: every frame of the split, up to max_voxels_per_frame voxels each.
    const auto feature_start = std::chrono::steady_clock::now();
    std::vector<at::Tensor> train_x, train_y;
    psa::Progress train_progress("features (train)", split.frames.size(), psa::progress_mode_for(common.quiet));
    for (std::size_t i : split.frames) {
      const psa::data::FrameRef& ref = train_all[i];
      const seg::SegSample sample = read_sample(ref, map, data);
      const at::Tensor features = seg::backbone_features(*backbone, sample, device, norm);
      const std::vector<std::int64_t> rows =
          seg::sample_rows(features.size(0), probe_params.max_voxels_per_frame, psa::hash64(ref.id) ^ probe_params.seed);
      const at::Tensor index = at::tensor(rows, at::kLong);
      train_x.push_back(features.index_select(0, index));
      train_y.push_back(at::tensor(sample.voxel_label, at::kLong).index_select(0, index));
      train_progress.advance();
    }
    train_progress.finish();
    const double train_feature_seconds = psa::seconds_since(feature_start);

    seg::LinearProbeReport report;
    const seg::LinearProbe probe = seg::train_linear_probe(at::cat(train_x).to(device), at::cat(train_y).to(device), map.num_classes(),
                                                           map.ignore_id(), probe_params, &report);
    train_x.clear();
    train_y.clear();
    psa::log::info("probe trained on " + std::to_string(report.voxels) + " voxels in " + std::to_string(report.seconds) +
                   " s, final loss " + std::to_string(report.epoch_loss.back()));

    const auto test_start = std::chrono::steady_clock::now();
    seg::ConfusionMatrix confusion(map.num_classes(), map.ignore_id());
    std::size_t points = 0;
    psa::Progress test_progress("probe (test)", test_frames.size(), psa::progress_mode_for(common.quiet));
    for (const psa::data::FrameRef& ref : test_frames) {
      const seg::SegSample sample = read_sample(ref, map, data);
      const at::Tensor features = seg::backbone_features(*backbone, sample, device, norm).to(device);
      const std::vector<std::uint16_t> predicted = seg::probe_predict_points(probe, features, sample);
      confusion.add(sample.point_label, predicted);
      points += predicted.size();
      test_progress.advance();
    }
    test_progress.finish();
    const double test_seconds = psa::seconds_since(test_start);

    nlohmann::json metrics = nlohmann::json::parse(confusion.to_json(map.class_names()));
    metrics["backbone"] = backbone_source;
    metrics["backbone_config"] = backbone->config().describe();
    metrics["norm"] = seg::to_string(norm);
    metrics["train_dataset"] = fs::absolute(train_dataset).lexically_normal().string();
    metrics["test_dataset"] = fs::absolute(test_dataset).lexically_normal().string();
    metrics["learning_map"] = map.dataset();
    metrics["labels_percent"] = labels_percent;
    metrics["train_frames"] = split.frames.size();
    metrics["train_voxels"] = report.voxels;
    metrics["test_frames"] = test_frames.size();
    metrics["test_points"] = points;
    metrics["probe"] = {{"epochs", probe_params.epochs},
                        {"batch_size", probe_params.batch_size},
                        {"lr", probe_params.lr},
                        {"weight_decay", probe_params.weight_decay},
                        {"max_voxels_per_frame", probe_params.max_voxels_per_frame},
                        {"class_balanced", probe_params.class_balanced},
                        {"seed", probe_params.seed},
                        {"voxel_size", voxel_size}};
    metrics["epoch_loss"] = report.epoch_loss;
    metrics["train_accuracy"] = report.train_accuracy;
    metrics["seconds"] = {{"train_features", train_feature_seconds}, {"probe", report.seconds}, {"test", test_seconds}};
    psa::write_file_atomic(fs::path(out) / "metrics.json", metrics.dump(1) + "\n");
    const std::string text = confusion.to_text(map.class_names());
    psa::write_file_atomic(fs::path(out) / "confusion.txt", text);
    std::fputs(text.c_str(), stdout);
    std::printf("probe: %zu training frames (%lld voxels), %zu test frames; features %.1f s, probe %.1f s, test %.1f s\n",
                split.frames.size(), static_cast<long long>(report.voxels), test_frames.size(), train_feature_seconds, report.seconds,
                test_seconds);
    return 0;
  });
}
