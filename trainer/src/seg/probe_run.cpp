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

// The backbone to probe, on `device` in eval mode, and how the metrics name it.
struct ProbedBackbone {
  psa::trainer::MinkUNet net{nullptr};
  std::string source;
};

ProbedBackbone probed_backbone(const ProbeRunOptions& o, const c10::Device& device) {
  ProbedBackbone b;
  if (o.backbone_file == "none") {
    at::manual_seed(o.init_seed);
    b.net = psa::trainer::MinkUNet(psa::trainer::minkunet_variant(o.variant));
    b.source = "random init (" + o.variant + ", seed " + std::to_string(o.init_seed) + ")";
  } else {
    b.net = load_any_backbone(o.backbone_file);
    const psa::FileIdentity id = psa::file_identity(o.backbone_file);
    b.source = fs::absolute(o.backbone_file).lexically_normal().string() + " (" + std::to_string(id.size) + " bytes, xxh3 " +
               psa::to_hex(id.hash) + ")";
  }
  b.net->to(device);
  b.net->eval();
  return b;
}

// Everything the run reads and decides before the (slow) feature pass, so a bad argument costs nothing.
struct ProbePlan {
  std::vector<psa::data::FrameRef> train_all, test_frames;
  seg::LabelSplit split;
  std::string dataset;  // the learning map's name
  seg::ProbeNorm norm = seg::ProbeNorm::frame;
  c10::Device device = c10::kCPU;
  seg::SegDataParams data;
};

ProbePlan plan_probe(const ProbeRunOptions& o) {
  o.probe.validate();
  if (!(o.voxel_size > 0)) throw psa::UsageError("--voxel-size must be > 0, got " + std::to_string(o.voxel_size));
  ProbePlan p;
  p.norm = seg::parse_probe_norm(o.norm);
  p.device = psa::trainer::train::resolve_device(o.device);
  p.train_all = frames_of(o.train_dataset, o.train_sequences, "training");
  p.test_frames = frames_of(o.test_dataset, o.test_sequences, "test");
  seg::LabelSplitParams split_params;
  split_params.percent = o.labels_percent;
  split_params.dataset = seg::resolve_learning_map(o.learning_map, p.train_all);
  p.split = seg::select_label_split(p.train_all, split_params);
  p.dataset = split_params.dataset;
  p.data.voxel.voxel_size = o.voxel_size;
  return p;
}

// Training features: every frame of the split, up to max_voxels_per_frame voxels each, with their labels.
struct TrainingFeatures {
  at::Tensor x, y;
  double seconds = 0;
};

TrainingFeatures training_features(const ProbeRunOptions& o, const ProbePlan& p, psa::trainer::MinkUNet& backbone, const psa::data::LearningMap& map) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<at::Tensor> xs, ys;
  psa::Progress progress("features (train)", p.split.frames.size(), psa::progress_mode_for(o.quiet));
  for (std::size_t i : p.split.frames) {
    const psa::data::FrameRef& ref = p.train_all[i];
    const seg::SegSample sample = read_sample(ref, map, p.data);
    const at::Tensor features = seg::backbone_features(*backbone, sample, p.device, p.norm);
    const std::vector<std::int64_t> rows = seg::sample_rows(features.size(0), o.probe.max_voxels_per_frame, psa::hash64(ref.id) ^ o.probe.seed);
    const at::Tensor index = at::tensor(rows, at::kLong);
    xs.push_back(features.index_select(0, index));
    ys.push_back(at::tensor(sample.voxel_label, at::kLong).index_select(0, index));
    progress.advance();
  }
  progress.finish();
  return {at::cat(xs).to(p.device), at::cat(ys).to(p.device), psa::seconds_since(start)};
}

// The probe's predictions on every point of the test frames.
struct TestScore {
  seg::ConfusionMatrix confusion;
  std::size_t points = 0;
  double seconds = 0;
};

TestScore score_on_test(const ProbeRunOptions& o, const ProbePlan& p, psa::trainer::MinkUNet& backbone, const seg::LinearProbe& probe,
                        const psa::data::LearningMap& map) {
  const auto start = std::chrono::steady_clock::now();
  TestScore t{seg::ConfusionMatrix(map.num_classes(), map.ignore_id())};
  psa::Progress progress("probe (test)", p.test_frames.size(), psa::progress_mode_for(o.quiet));
  for (const psa::data::FrameRef& ref : p.test_frames) {
    const seg::SegSample sample = read_sample(ref, map, p.data);
    const at::Tensor features = seg::backbone_features(*backbone, sample, p.device, p.norm).to(p.device);
    const std::vector<std::uint16_t> predicted = seg::probe_predict_points(probe, features, sample);
    t.confusion.add(sample.point_label, predicted);
    t.points += predicted.size();
    progress.advance();
  }
  progress.finish();
  t.seconds = psa::seconds_since(start);
  return t;
}

void write_probe_results(const ProbeRunOptions& o, const ProbePlan& p, const ProbedBackbone& backbone, const psa::data::LearningMap& map,
                         const seg::LinearProbeReport& report, double feature_seconds, const TestScore& test) {
  nlohmann::json metrics = nlohmann::json::parse(test.confusion.to_json(map.class_names()));
  metrics["backbone"] = backbone.source;
  metrics["backbone_config"] = backbone.net->config().describe();
  metrics["norm"] = seg::to_string(p.norm);
  metrics["train_dataset"] = fs::absolute(o.train_dataset).lexically_normal().string();
  metrics["test_dataset"] = fs::absolute(o.test_dataset).lexically_normal().string();
  metrics["learning_map"] = map.dataset();
  metrics["labels_percent"] = o.labels_percent;
  metrics["train_frames"] = p.split.frames.size();
  metrics["train_voxels"] = report.voxels;
  metrics["test_frames"] = p.test_frames.size();
  metrics["test_points"] = test.points;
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
  metrics["seconds"] = {{"train_features", feature_seconds}, {"probe", report.seconds}, {"test", test.seconds}};
  psa::write_file_atomic(fs::path(o.out) / "metrics.json", metrics.dump(1) + "\n");
  const std::string text = test.confusion.to_text(map.class_names());
  psa::write_file_atomic(fs::path(o.out) / "confusion.txt", text);
  std::fputs(text.c_str(), stdout);
  std::printf("probe: %zu training frames (%lld voxels), %zu test frames; features %.1f s, probe %.1f s, test %.1f s\n", p.split.frames.size(),
              static_cast<long long>(report.voxels), p.test_frames.size(), feature_seconds, report.seconds, test.seconds);
}

}  // namespace

void run_linear_probe_experiment(const ProbeRunOptions& o) {
  psa::trainer::keep_freed_memory_for_reuse();
  const ProbePlan plan = plan_probe(o);
  psa::trainer::set_compute_threads(o.threads);
  const psa::data::LearningMap& map = psa::data::learning_map(plan.dataset);
  ProbedBackbone backbone = probed_backbone(o, plan.device);
  psa::log::info("probe of " + backbone.source + ": " + backbone.net->config().describe() + ", norm " + seg::to_string(plan.norm));
  TrainingFeatures train = training_features(o, plan, backbone.net, map);
  seg::LinearProbeReport report;
  const seg::LinearProbe probe = seg::train_linear_probe(train.x, train.y, map.num_classes(), map.ignore_id(), o.probe, &report);
  const double feature_seconds = train.seconds;
  train = {};
  psa::log::info("probe trained on " + std::to_string(report.voxels) + " voxels in " + std::to_string(report.seconds) + " s, final loss " +
                 std::to_string(report.epoch_loss.back()));
  const TestScore test = score_on_test(o, plan, backbone.net, probe, map);
  write_probe_results(o, plan, backbone, map, report, feature_seconds, test);
}

}  // namespace psa::trainer::seg
