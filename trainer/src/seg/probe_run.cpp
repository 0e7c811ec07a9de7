#include "psa/trainer/seg/probe_run.hpp"

#include <ATen/ATen.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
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


namespace psa::trainer::seg {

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

void run_linear_probe_experiment(const ProbeRunOptions& o) {
  psa::trainer::keep_freed_memory_for_reuse();
  o.probe.validate();
  if (!(o.voxel_size > 0)) throw psa::UsageError("--voxel-size must be > 0, got " + std::to_string(o.voxel_size));
  const seg::ProbeNorm norm = seg::parse_probe_norm(o.norm);
  const c10::Device device = psa::trainer::train::resolve_device(o.device);
  psa::trainer::set_compute_threads(o.threads);

  // Everything is checked before the (slow) feature pass, so a bad argument costs nothing.
  const std::vector<psa::data::FrameRef> train_all = frames_of(o.train_dataset, o.train_sequences, "training");
  const std::vector<psa::data::FrameRef> test_frames = frames_of(o.test_dataset, o.test_sequences, "test");
  seg::LabelSplitParams split_params;
  split_params.percent = o.labels_percent;
  split_params.dataset = seg::resolve_learning_map(o.learning_map, train_all);
  const seg::LabelSplit split = seg::select_label_split(train_all, split_params);
  const psa::data::LearningMap& map = psa::data::learning_map(split_params.dataset);

  psa::trainer::MinkUNet backbone{nullptr};
  std::string backbone_source;
  if (o.backbone_file == "none") {
    at::manual_seed(o.init_seed);
    backbone = psa::trainer::MinkUNet(psa::trainer::minkunet_variant(o.variant));
    backbone_source = "random init (" + o.variant + ", seed " + std::to_string(o.init_seed) + ")";
  } else {
    backbone = load_any_backbone(o.backbone_file);
    const psa::FileIdentity id = psa::file_identity(o.backbone_file);
    backbone_source = fs::absolute(o.backbone_file).lexically_normal().string() + " (" + std::to_string(id.size) + " bytes, xxh3 " +
                      psa::to_hex(id.hash) + ")";
  }
  backbone->to(device);
  backbone->eval();
  psa::log::info("probe of " + backbone_source + ": " + backbone->config().describe() + ", norm " + seg::to_string(norm));

  seg::SegDataParams data;
  data.voxel.voxel_size = o.voxel_size;

  // Training features: every frame of the split, up to max_voxels_per_frame voxels each.
  const auto feature_start = std::chrono::steady_clock::now();
  std::vector<at::Tensor> train_x, train_y;
  psa::Progress train_progress("features (train)", split.frames.size(), psa::progress_mode_for(o.quiet));
  for (std::size_t i : split.frames) {
    const psa::data::FrameRef& ref = train_all[i];
    const seg::SegSample sample = read_sample(ref, map, data);
    const at::Tensor features = seg::backbone_features(*backbone, sample, device, norm);
    const std::vector<std::int64_t> rows =
        seg::sample_rows(features.size(0), o.probe.max_voxels_per_frame, psa::hash64(ref.id) ^ o.probe.seed);
    const at::Tensor index = at::tensor(rows, at::kLong);
    train_x.push_back(features.index_select(0, index));
    train_y.push_back(at::tensor(sample.voxel_label, at::kLong).index_select(0, index));
    train_progress.advance();
  }
  train_progress.finish();
  const double train_feature_seconds = psa::seconds_since(feature_start);

  seg::LinearProbeReport report;
  const seg::LinearProbe probe = seg::train_linear_probe(at::cat(train_x).to(device), at::cat(train_y).to(device), map.num_classes(),
                                                         map.ignore_id(), o.probe, &report);
  train_x.clear();
  train_y.clear();
  psa::log::info("probe trained on " + std::to_string(report.voxels) + " voxels in " + std::to_string(report.seconds) +
                 " s, final loss " + std::to_string(report.epoch_loss.back()));

  const auto test_start = std::chrono::steady_clock::now();
  seg::ConfusionMatrix confusion(map.num_classes(), map.ignore_id());
  std::size_t points = 0;
  psa::Progress test_progress("probe (test)", test_frames.size(), psa::progress_mode_for(o.quiet));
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
  metrics["train_dataset"] = fs::absolute(o.train_dataset).lexically_normal().string();
  metrics["test_dataset"] = fs::absolute(o.test_dataset).lexically_normal().string();
  metrics["learning_map"] = map.dataset();
  metrics["labels_percent"] = o.labels_percent;
  metrics["train_frames"] = split.frames.size();
  metrics["train_voxels"] = report.voxels;
  metrics["test_frames"] = test_frames.size();
  metrics["test_points"] = points;
  metrics["probe"] = {{"epochs", o.probe.epochs},
                      {"batch_size", o.probe.batch_size},
                      {"lr", o.probe.lr},
                      {"weight_decay", o.probe.weight_decay},
                      {"max_voxels_per_frame", o.probe.max_voxels_per_frame},
                      {"class_balanced", o.probe.class_balanced},
                      {"seed", o.probe.seed},
                      {"voxel_size", o.voxel_size}};
  metrics["epoch_loss"] = report.epoch_loss;
  metrics["train_accuracy"] = report.train_accuracy;
  metrics["seconds"] = {{"train_features", train_feature_seconds}, {"probe", report.seconds}, {"test", test_seconds}};
  psa::write_file_atomic(fs::path(o.out) / "metrics.json", metrics.dump(1) + "\n");
  const std::string text = confusion.to_text(map.class_names());
  psa::write_file_atomic(fs::path(o.out) / "confusion.txt", text);
  std::fputs(text.c_str(), stdout);
  std::printf("probe: %zu training frames (%lld voxels), %zu test frames; features %.1f s, probe %.1f s, test %.1f s\n",
              split.frames.size(), static_cast<long long>(report.voxels), test_frames.size(), train_feature_seconds, report.seconds,
              test_seconds);
}

}  // namespace psa::trainer::seg
