// Detection speed beside segmentation on the same backbone and the same voxels, in one run: the backbone's own
// forward (no gradient), psa-detect's prediction (forward, heat-map decoding, NMS, label_2 objects), a detection
// training step (forward, focal + L1 loss, backward, AdamW) and a segmentation fine-tuning step (forward, CE,
// backward, SGD), per frame, median over repeats.
//   bench_detect [--dataset KITTI/training] [--backbone cpu] [--bev-channels 64] [--head-channels 64] [--regression-radius 1]
//                [--repeats 5] [--threads 1]
#include <ATen/ATen.h>
#include <torch/optim/adamw.h>
#include <torch/optim/sgd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/frame.hpp"
#include "psa/trainer/det/detect_train.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/seg/seg_model.hpp"

namespace fs = std::filesystem;
namespace det = psa::trainer::det;

namespace {

// Median of `repeats` timed runs after one warm-up (allocator, kernel maps).
template <class Body>
double median_ms(int repeats, Body&& body) {
  return psa::time_runs(repeats, 1, body).median_ms;
}

struct BenchOptions {
  std::string dataset = "../shared/data/real/kitti_object/training", backbone = "cpu";
  int repeats = 5, threads = 1;
  int bev_channels = det::DetectionModelConfig{}.bev_channels;
  int head_channels = det::DetectionModelConfig{}.head_channels;
  int regression_radius = det::CenterTargetParams{}.regression_radius;
};

void add_options(CLI::App& app, BenchOptions& o) {
  app.add_option("--dataset", o.dataset, "KITTI-layout split (velodyne, label_2, calib)");
  app.add_option("--backbone", o.backbone, "MinkUNet variant");
  struct Count {
    const char* flag;
    int* value;
    const char* help;
  };
  for (const Count& c : {Count{"--repeats", &o.repeats, "timed repeats per measurement"},
                         Count{"--threads", &o.threads, "compute threads"},
                         Count{"--bev-channels", &o.bev_channels, "width of the BEV trunk (model.bev_channels)"},
                         Count{"--head-channels", &o.head_channels, "hidden 3x3 layer before each head (model.head_channels; 0 = none)"},
                         Count{"--regression-radius", &o.regression_radius, "cells around each centre with regression targets (data.regression_radius)"}})
    app.add_option(c.flag, *c.value, c.help);
}

// The first frame of the split as the detector sees it.
struct BenchInput {
  det::DetectConfig cfg;
  det::DetectionFrame frame;
  det::DetectionSample sample;
  psa::data::KittiCalib calib;
  psa::trainer::VoxelBatch batch;
};

BenchInput load_input(const BenchOptions& o) {
  BenchInput in;
  in.cfg.model.backbone = psa::trainer::minkunet_variant(o.backbone);
  in.cfg.model.bev_channels = o.bev_channels;
  in.cfg.model.head_channels = o.head_channels;
  in.cfg.sample.targets.regression_radius = o.regression_radius;
  in.cfg.resolve();
  in.frame = det::discover_detection_frames(o.dataset, "", /*need_labels=*/true).front();
  const psa::PointCloud cloud = psa::data::read_frame(in.frame.ref).cloud;
  in.calib = psa::data::read_kitti_calib(in.frame.calib);
  const auto gt = psa::data::kitti_objects_to_gt_boxes(psa::data::read_kitti_label(in.frame.label), in.calib);
  in.sample = det::make_detection_sample(cloud, gt, in.cfg.sample, in.cfg.augment, nullptr);
  in.batch = psa::trainer::make_voxel_batch({&in.sample.voxels}, at::TensorOptions().dtype(at::kFloat));
  return in;
}

// One detection training step (focal + weighted regression loss, AdamW), batch 1.
double detection_step_ms(det::DetectionModel& model, const BenchInput& in, int repeats) {
  model->train();
  torch::optim::AdamW adam(model->parameters(), torch::optim::AdamWOptions(1e-4));
  const at::Tensor heat = in.sample.targets.heatmap.unsqueeze(0);
  const auto& t = in.sample.targets;
  return median_ms(repeats, [&] {
    adam.zero_grad();
    const det::DetectionOutput out = model->forward(in.batch);
    const at::Tensor loss = det::center_focal_loss(out.logits, heat) +
                            0.25 * det::center_regression_loss_sum(out.regression[0], t.index, t.regression, t.weight) /
                                static_cast<double>(std::max<std::int64_t>(t.objects, 1));
    loss.backward();
    adam.step();
  });
}

// One segmentation fine-tuning step on the same backbone and voxels (random labels, SGD), batch 1.
double segmentation_step_ms(psa::trainer::seg::SegModel& seg_model, const BenchInput& in, int repeats) {
  const psa::trainer::seg::SegModelConfig& seg_config = seg_model->config();
  seg_model->train();
  torch::optim::SGD sgd(seg_model->parameters(), torch::optim::SGDOptions(1e-4));
  const at::Tensor labels = at::randint(0, seg_config.num_classes, {in.batch.tensor.rows()}, at::kLong);
  return median_ms(repeats, [&] {
    sgd.zero_grad();
    const at::Tensor loss = at::cross_entropy_loss(seg_model->forward(in.batch.tensor), labels);
    loss.backward();
    sgd.step();
  });
}

void run_bench(const BenchOptions& o) {
  psa::trainer::set_compute_threads(o.threads);
  const c10::Device cpu(c10::kCPU);
  const BenchInput in = load_input(o);
  at::manual_seed(0);
  det::DetectionModel model(in.cfg.model);
  psa::trainer::seg::SegModelConfig seg_config;
  seg_config.backbone = in.cfg.model.backbone;
  psa::trainer::seg::SegModel seg_model(seg_config);
  model->eval();
  const double backbone_ms = median_ms(o.repeats, [&] {
    at::NoGradGuard no_grad;
    (void)model->backbone()->forward(in.batch.tensor);
  });
  const double predict_ms =
      median_ms(o.repeats, [&] { (void)det::predict_objects(*model, in.sample, in.calib, in.cfg.predict, cpu); });
  const double det_step_ms = detection_step_ms(model, in, o.repeats);
  const double seg_step_ms = segmentation_step_ms(seg_model, in, o.repeats);
  std::printf("bench_detect: frame %s, %lld points in range, %lld voxels, backbone %s, BEV trunk %d channels, head layers %d channels, regression radius %d, %d thread(s), median of %d\n",
              in.frame.ref.id.c_str(), static_cast<long long>(in.sample.points.size()), static_cast<long long>(in.sample.voxels.voxels()), o.backbone.c_str(),
              o.bev_channels, o.head_channels, o.regression_radius, o.threads, o.repeats);
  std::printf("%-44s %10s %8s\n", "measurement", "ms/frame", "ratio");
  std::printf("%-44s %10.1f %8.2f\n", "backbone forward (no grad)", backbone_ms, 1.0);
  std::printf("%-44s %10.1f %8.2f\n", "detection predict (forward+decode+NMS)", predict_ms, predict_ms / backbone_ms);
  std::printf("%-44s %10.1f %8.2f\n", "detection training step (batch 1)", det_step_ms, det_step_ms / backbone_ms);
  std::printf("%-44s %10.1f %8.2f\n", "segmentation fine-tuning step (batch 1)", seg_step_ms, seg_step_ms / backbone_ms);
  std::printf("detection step / segmentation step: %.2f\n", det_step_ms / seg_step_ms);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Detection vs segmentation speed on one backbone (docs/detection.md)", "bench_detect"};
  BenchOptions o;
  add_options(app, o);
  CLI11_PARSE(app, argc, argv);
  try {
    if (!fs::exists(o.dataset)) {
      std::printf("bench_detect: %s not found (run from the project root with ../shared beside it, or pass --dataset)\n", o.dataset.c_str());
      return 0;
    }
    run_bench(o);
    return 0;
  } catch (const psa::Error& e) {
    std::fprintf(stderr, "bench_detect: %s\n", e.what());
    return 1;
  }
}
