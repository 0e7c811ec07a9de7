#include "psa/trainer/det/detect_train.hpp"

#include <ATen/ATen.h>
#include <torch/optim/adamw.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>
#include <set>

#include <nlohmann/json.hpp>

#include "psa/augment/random.hpp"
#include "psa/common/box_nms.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/frame.hpp"
#include "psa/trainer/det/kitti_ap.hpp"
#include "psa/trainer/sparse_tensor.hpp"
#include "psa/trainer/train/gradient_clipping.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "psa/trainer/train/epoch_order.hpp"
#include "psa/trainer/train/training_state.hpp"

namespace psa::trainer::det {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;


// end + (start - end) / 2 * (1 + cos(pi * t)), t in [0, 1].
double cosine_between(double start, double end, double t) { return end + 0.5 * (start - end) * (1.0 + std::cos(kPi * t)); }


std::vector<data::GtBox> read_frame_gt(const DetectionFrame& f) {
  return data::kitti_objects_to_gt_boxes(data::read_kitti_label(f.label), data::read_kitti_calib(f.calib));
}


void check_training_inputs(const DetectionModelImpl& model, const std::vector<DetectionFrame>& frames, const DetectConfig& config) {
  config.train.validate();
  if (frames.empty()) throw UsageError("detection training needs at least one frame");
  if (!(model.config().grid.x_min == config.sample.grid.x_min && model.config().grid.cell == config.sample.grid.cell &&
        model.config().classes == config.sample.classes))
    throw UsageError("the model's grid and classes differ from the sample parameters'");
}

// The GT database of the training frames, read once in frame order (a resumed run rebuilds the same one).
GtDatabase build_gt_database(const std::vector<DetectionFrame>& frames, const DetectConfig& config) {
  GtDatabase database;
  for (const DetectionFrame& f : frames) {
    try {
      database.add_frame(data::read_frame(f.ref).cloud, read_frame_gt(f), config.sample.classes, config.gt_sampling.min_points);
    } catch (const Error& e) {
      throw e.with_context({f.ref.points.string(), f.ref.id});
    }
  }
  log::info("GT database: " + std::to_string(database.size()) + " objects from " + std::to_string(frames.size()) + " frames");
  return database;
}

// The samples of this rank's block of one step: slots first .. first + batch_size of the epoch order, each with its
// own seeded generator (step, slot - global_first), which drives the GT pasting (when `database` is given) and the
// augmentation, so a frame is augmented the same whichever rank loads it. A block past the end of a short last
// batch wraps to the epoch's first frames, so every rank has frames for the collectives; one process never wraps.
std::vector<DetectionSample> load_batch(const std::vector<DetectionFrame>& frames, const std::vector<std::size_t>& order, std::size_t global_first,
                                        std::size_t first, std::int64_t step, const DetectConfig& config, const GtDatabase* database) {
  const std::size_t n = frames.size(), batch = static_cast<std::size_t>(config.train.batch_size);
  const std::size_t last = first < n ? std::min(n, first + batch) : first + 1;
  std::vector<DetectionSample> samples;
  for (std::size_t slot = first; slot < last; ++slot) {
    const DetectionFrame& f = frames[order[slot % n]];
    augment::Rng rng(augment::mix_seed(augment::mix_seed(config.train.seed, static_cast<std::uint64_t>(step)), slot - global_first));
    try {
      PointCloud cloud = data::read_frame(f.ref).cloud;
      std::vector<data::GtBox> gt = read_frame_gt(f);
      if (database) paste_gt_objects(cloud, gt, *database, config.gt_sampling, rng);
      samples.push_back(make_detection_sample(cloud, gt, config.sample, config.augment, config.augment_enabled ? &rng : nullptr));
    } catch (const Error& e) {
      throw e.with_context({f.ref.points.string(), f.ref.id});
    }
  }
  return samples;
}

// The sum of `value` over ranks (itself with one process).
double sum_over_ranks(const Collectives& collectives, double value) {
  if (collectives.world_size() == 1) return value;
  return collectives.all_reduce_sum(at::full({1}, value, at::kDouble)).item<double>();
}

struct StepLosses {
  at::Tensor total, heatmap, regression;
  std::int64_t objects = 0;
};

// Focal loss over the batch's heat maps plus the weighted L1 at the centres, each divided by its count over every
// rank's frames (centres for the focal loss, objects for the L1), so the per-rank losses add up to the loss of the
// whole global batch and the gradients are summed over ranks. One process: the batch's own counts.
StepLosses detection_losses(const DetectionOutput& out, const std::vector<DetectionSample>& samples, const DetectTrainParams& p,
                            const c10::Device& device, const Collectives& collectives) {
  StepLosses l;
  std::vector<at::Tensor> heatmaps;
  for (const DetectionSample& s : samples) heatmaps.push_back(s.targets.heatmap);
  const FocalLossParts focal = center_focal_loss_parts(out.logits, at::stack(heatmaps).to(device));
  const at::Tensor centres = collectives.world_size() == 1 ? focal.centres : collectives.all_reduce_sum(focal.centres.detach());
  l.heatmap = focal.sum / centres.clamp_min(1.0);
  l.regression = at::zeros({}, out.regression.options());
  for (std::size_t b = 0; b < samples.size(); ++b) {
    const CenterTargets& t = samples[b].targets;
    l.regression = l.regression + center_regression_loss_sum(out.regression[static_cast<std::int64_t>(b)], t.index.to(device),
                                                             t.regression.to(device), t.weight.to(device));
    l.objects += t.objects;
  }
  const double objects = sum_over_ranks(collectives, static_cast<double>(l.objects));
  l.regression = l.regression / std::max(objects, 1.0);
  l.total = l.heatmap + p.regression_weight * l.regression;
  return l;
}

void set_adam_schedule(torch::optim::AdamW& optimizer, double lr, double beta1, double beta2) {
  for (auto& group : optimizer.param_groups()) {
    auto& options = static_cast<torch::optim::AdamWOptions&>(group.options());
    options.lr(lr);
    options.betas({beta1, beta2});
  }
}

}  // namespace

void DetectTrainParams::validate() const {
  const auto require = [](bool ok, const std::string& what) {
    if (!ok) throw UsageError("train." + what);
  };
  require(epochs >= 1, "epochs must be >= 1, got " + std::to_string(epochs));
  require(batch_size >= 1, "batch_size must be >= 1, got " + std::to_string(batch_size));
  require(max_steps >= 0, "max_steps must be >= 0, got " + std::to_string(max_steps));
  require(warmup_steps >= 0, "warmup_steps must be >= 0, got " + std::to_string(warmup_steps));
  require(lr > 0 && std::isfinite(lr), "lr must be > 0, got " + std::to_string(lr));
  require(weight_decay >= 0 && std::isfinite(weight_decay), "weight_decay must be >= 0, got " + std::to_string(weight_decay));
  require(div_factor >= 1 && std::isfinite(div_factor), "div_factor must be >= 1, got " + std::to_string(div_factor));
  require(pct_start > 0 && pct_start < 1, "pct_start must lie in (0, 1), got " + std::to_string(pct_start));
  require(beta1_low > 0 && beta1_low <= beta1_high && beta1_high < 1, "beta1_low and beta1_high must satisfy 0 < low <= high < 1");
  require(beta2 > 0 && beta2 < 1, "beta2 must lie in (0, 1), got " + std::to_string(beta2));
  require(std::isfinite(grad_clip), "grad_clip must be finite");
  require(regression_weight >= 0 && std::isfinite(regression_weight), "regression_weight must be >= 0");
  require(checkpoint_every >= 0, "checkpoint_every must be >= 0");
  require(log_every >= 1, "log_every must be >= 1");
}

double one_cycle_lr(const DetectTrainParams& p, std::int64_t step, std::int64_t total) {
  const double peak_at = p.pct_start * static_cast<double>(total), s = static_cast<double>(step);
  const double low = p.lr / p.div_factor;
  if (s < peak_at) return cosine_between(low, p.lr, s / peak_at);
  return cosine_between(p.lr, low / 1e4, (s - peak_at) / std::max(1.0, static_cast<double>(total) - peak_at));
}

double one_cycle_beta1(const DetectTrainParams& p, std::int64_t step, std::int64_t total) {
  const double peak_at = p.pct_start * static_cast<double>(total), s = static_cast<double>(step);
  if (s < peak_at) return cosine_between(p.beta1_high, p.beta1_low, s / peak_at);
  return cosine_between(p.beta1_low, p.beta1_high, (s - peak_at) / std::max(1.0, static_cast<double>(total) - peak_at));
}

config::Params DetectConfig::params() {
  config::Params p;
  p.add_choice("model.backbone", &backbone, minkunet_variant_names(), "MinkUNet variant without --pretrained (with one: its own)");
  p.add("model.bev_channels", &model.bev_channels, "width of the 2-D BEV trunk (32)");
  p.add("model.bev_layers", &model.bev_layers, "3x3 conv layers of the BEV trunk (2)");
  p.add("model.head_channels", &model.head_channels, "a 3x3 conv + BN + ReLU of this width before each head; 0 = 1x1 heads on the trunk (0)");
  p.add("model.bev_geometry", &model.bev_geometry, "also give the trunk each cell's highest and lowest z and occupancy (true)");
  p.add("model.heatmap_prior", &model.heatmap_prior, "initial centre probability of the heat maps (0.1)");
  p.add("grid.x_min", &model.grid.x_min, "detection range, m (0)");
  p.add("grid.x_max", &model.grid.x_max, "detection range, m (70.4)");
  p.add("grid.y_min", &model.grid.y_min, "detection range, m (-40)");
  p.add("grid.y_max", &model.grid.y_max, "detection range, m (40)");
  p.add("grid.cell", &model.grid.cell, "BEV cell, m (0.4)");
  p.add("data.z_min", &sample.z_min, "points below are dropped, m (-3)");
  p.add("data.z_max", &sample.z_max, "points above are dropped, m (1)");
  p.add("data.voxel_size", &sample.voxel.voxel_size, "voxel edge, m (0.1, as pretrained)");
  p.add("data.min_overlap", &sample.targets.min_overlap, "Gaussian radius rule: IoU kept under a corner shift (0.1)");
  p.add("data.min_radius", &sample.targets.min_radius, "smallest Gaussian radius, cells (2)");
  p.add("data.regression_radius", &sample.targets.regression_radius, "regression also learnt this many cells around each centre, Gaussian-weighted (0)");
  p.add("augment.enabled", &augment_enabled, "train-time flip, rotation, scaling (true)");
  p.add("augment.flip_probability", &augment.flip_probability, "y -> -y probability (0.5)");
  p.add("augment.max_rotation_rad", &augment.max_rotation_rad, "global rotation about z, +-radians (pi/4)");
  p.add("augment.scale_low", &augment.scale_low, "smallest global scaling (0.95)");
  p.add("augment.scale_high", &augment.scale_high, "largest global scaling (1.05)");
  p.add("augment.gt_sampling.enabled", &gt_sampling.enabled, "paste database objects into training samples (true)");
  p.add("augment.gt_sampling.car", &gt_sampling_car, "Car objects pasted per sample at most (15)");
  p.add("augment.gt_sampling.pedestrian", &gt_sampling_pedestrian, "Pedestrian objects pasted per sample at most (10)");
  p.add("augment.gt_sampling.cyclist", &gt_sampling_cyclist, "Cyclist objects pasted per sample at most (10)");
  p.add("augment.gt_sampling.min_points", &gt_sampling.min_points, "points an object needs to enter the database (5)");
  p.add("train.epochs", &train.epochs, "passes over the training frames (80)");
  p.add("train.batch_size", &train.batch_size, "frames per step (4)");
  p.add("train.max_steps", &train.max_steps, "stop after this many steps; 0 = epochs x steps per epoch");
  p.add("train.warmup_steps", &train.warmup_steps, "first steps with the backbone frozen, BN statistics included (0)");
  p.add("train.lr", &train.lr, "one-cycle peak learning rate (0.006)");
  p.add("train.weight_decay", &train.weight_decay, "decoupled weight decay (0.01)");
  p.add("train.div_factor", &train.div_factor, "one-cycle start = lr / div_factor (10)");
  p.add("train.pct_start", &train.pct_start, "share of steps rising to the peak (0.4)");
  p.add("train.beta1_high", &train.beta1_high, "Adam beta1 at the ends of the cycle (0.95)");
  p.add("train.beta1_low", &train.beta1_low, "Adam beta1 at the peak (0.85)");
  p.add("train.beta2", &train.beta2, "Adam beta2 (0.99)");
  p.add("train.grad_clip", &train.grad_clip, "max gradient L2 norm (10; <= 0 off)");
  p.add("train.regression_weight", &train.regression_weight, "L1 regression weight against the heat-map loss (0.25)");
  p.add("train.seed", &train.seed, "data order, augmentation, head initialisation");
  p.add("train.checkpoint_every", &train.checkpoint_every, "steps between checkpoints; 0 = every epoch end");
  p.add("train.keep_checkpoints", &train.keep_checkpoints, "step checkpoints kept besides last.ckpt");
  p.add("train.log_every", &train.log_every, "steps between log.jsonl lines");
  p.add("predict.top_k", &predict.top_k, "peaks decoded per frame (100)");
  p.add("predict.min_score", &predict.min_score, "lower-scoring detections are dropped (0.1)");
  p.add("predict.nms_iou", &predict.nms_iou, "per-class BEV NMS IoU threshold (0.1)");
  p.add("predict.image_width", &predict.image_width, "px, the label_2 image (1242)");
  p.add("predict.image_height", &predict.image_height, "px (375)");
  return p;
}

void DetectConfig::resolve() {
  for (const int n : {gt_sampling_car, gt_sampling_pedestrian, gt_sampling_cyclist})
    if (n < 0) throw UsageError("augment.gt_sampling counts must be >= 0, got " + std::to_string(n));
  gt_sampling.per_class = {{"Car", gt_sampling_car}, {"Pedestrian", gt_sampling_pedestrian}, {"Cyclist", gt_sampling_cyclist}};
  sample.grid = model.grid;
  sample.classes = model.classes;
  model.validate();
  train.validate();
  if (!(augment.scale_low > 0 && augment.scale_low <= augment.scale_high))
    throw UsageError("augment.scale_low and scale_high must satisfy 0 < low <= high");
  if (!(augment.flip_probability >= 0 && augment.flip_probability <= 1)) throw UsageError("augment.flip_probability must lie in [0, 1]");
  if (!(sample.z_max > sample.z_min)) throw UsageError("data.z_max must exceed data.z_min");
  if (predict.top_k < 1) throw UsageError("predict.top_k must be >= 1");
  if (!(predict.nms_iou >= 0 && predict.nms_iou <= 1)) throw UsageError("predict.nms_iou must lie in [0, 1]");
}

std::vector<DetectionFrame> discover_detection_frames(const fs::path& split, const fs::path& image_set, bool need_labels) {
  std::vector<data::FrameRef> refs = data::discover_frames(split);
  if (!image_set.empty()) {
    const std::vector<std::string> ids = read_kitti_image_set(image_set);
    const std::set<std::string> wanted(ids.begin(), ids.end());
    std::set<std::string> present;
    std::vector<data::FrameRef> kept;
    for (auto& r : refs)
      if (wanted.count(r.id)) {
        present.insert(r.id);
        kept.push_back(std::move(r));
      }
    for (const std::string& id : ids)
      if (!present.count(id)) throw Error("frame " + id + " of the image set is not in " + split.string(), {image_set.string(), id});
    refs = std::move(kept);
  }
  std::vector<DetectionFrame> out;
  std::error_code ec;
  for (const auto& r : refs) {
    DetectionFrame f;
    f.ref = r;
    const fs::path root = r.points.parent_path().parent_path();
    const std::string stem = r.points.stem().string();
    f.calib = root / "calib" / (stem + ".txt");
    f.label = root / "label_2" / (stem + ".txt");
    if (!fs::exists(f.calib, ec)) throw Error("frame " + r.id + " has no calibration " + f.calib.string(), {r.points.string(), r.id});
    if (!fs::exists(f.label, ec)) {
      if (need_labels) throw Error("frame " + r.id + " has no label file " + f.label.string(), {r.points.string(), r.id});
      f.label.clear();
    }
    out.push_back(std::move(f));
  }
  if (out.empty()) throw UsageError("no frames in " + split.string());
  return out;
}

void set_backbone_frozen(DetectionModelImpl& model, bool frozen) {
  for (at::Tensor& p : model.backbone()->parameters()) p.set_requires_grad(!frozen);
  if (frozen) model.backbone()->eval();
  else if (model.is_training()) model.backbone()->train();
}

namespace {

// One step's results, for the log, the progress line and the loss checks.
struct DetectStep {
  StepLosses loss;       // this rank's losses (their scalars summed over ranks where reported)
  double loss_value = 0;  // the global loss
  double grad_norm = 0, lr = 0, beta1 = 0;
  std::int64_t frames = 0, voxels = 0;
};

// Forward, losses, backward, clipping and the one-cycle AdamW update of this rank's block of the global batch.
DetectStep train_step(DetectionModelImpl& model, torch::optim::AdamW& optimizer, const std::vector<DetectionSample>& samples,
                      std::int64_t step, std::int64_t total, const DetectTrainParams& p, const c10::Device& device,
                      const Collectives& collectives, const DetectHooks& hooks, const std::string& first_frame) {
  std::vector<const Voxelization*> voxels;
  for (const DetectionSample& s : samples) voxels.push_back(&s.voxels);
  const VoxelBatch batch = make_voxel_batch(voxels, at::TensorOptions().dtype(at::kFloat).device(device));
  optimizer.zero_grad();
  DetectStep r{detection_losses(model.forward(batch), samples, p, device, collectives)};
  r.frames = static_cast<std::int64_t>(samples.size());
  r.voxels = batch.tensor.rows();
  // Every rank sees the global loss, so a non-finite one stops them all at the same step.
  r.loss_value = sum_over_ranks(collectives, r.loss.total.item<double>());
  if (!std::isfinite(r.loss_value)) throw Error("non-finite loss at step " + std::to_string(step + 1) + "; lower train.lr", {"", first_frame});
  if (hooks.before_backward) hooks.before_backward();
  r.loss.total.backward();
  if (hooks.after_backward) hooks.after_backward();
  std::vector<at::Tensor> trained;
  for (const at::Tensor& t : model.parameters())
    if (t.requires_grad()) trained.push_back(t);
  r.grad_norm = train::clip_gradient_norm(trained, p.grad_clip);
  r.lr = one_cycle_lr(p, step, total);
  r.beta1 = one_cycle_beta1(p, step, total);
  set_adam_schedule(optimizer, r.lr, r.beta1, p.beta2);
  optimizer.step();
  return r;
}

// The log line of step `done`. The loss parts are summed over ranks here, a collective on every rank, which is why
// every rank calls this at logging steps; objects and frames are this rank's.
nlohmann::json log_record(const DetectStep& r, std::int64_t done, std::int64_t epoch, bool frozen, const Collectives& collectives) {
  return {{"step", done},
          {"epoch", epoch},
          {"lr", r.lr},
          {"beta1", r.beta1},
          {"loss", r.loss_value},
          {"loss_heatmap", sum_over_ranks(collectives, r.loss.heatmap.item<double>())},
          {"loss_regression", sum_over_ranks(collectives, r.loss.regression.item<double>())},
          {"grad_norm", r.grad_norm},
          {"frozen_backbone", frozen},
          {"frames", r.frames},
          {"objects", r.loss.objects},
          {"voxels", r.voxels}};
}

void write_checkpoint(const train::RunDirectory& run, const train::TrainingStateRefs& refs, std::uint64_t config_hash,
                      const DetectTrainParams& p, std::int64_t done, std::int64_t per_epoch) {
  train::TrainingStateInfo info;
  info.step = done;
  info.epoch = done / per_epoch;
  info.batch_in_epoch = done % per_epoch;
  info.seed = p.seed;
  info.config_hash = config_hash;
  info.extra["tool"] = "psa-detect";
  run.write_checkpoint(done, train::serialize_training_state(refs, info), p.keep_checkpoints);
}

}  // namespace

DetectTrainResult run_detection_training(DetectionModelImpl& model, const train::RunDirectory& run, const std::vector<DetectionFrame>& frames,
                                         const DetectConfig& config, std::uint64_t config_hash, const c10::Device& device, bool resume,
                                         bool quiet, const Collectives& collectives, const DetectHooks& hooks) {
  const DetectTrainParams& p = config.train;
  check_training_inputs(model, frames, config);
  const std::size_t n = frames.size();
  const std::size_t global_batch = static_cast<std::size_t>(p.batch_size) * static_cast<std::size_t>(collectives.world_size());
  const std::int64_t per_epoch = static_cast<std::int64_t>((n + global_batch - 1) / global_batch);
  const std::int64_t total = p.max_steps > 0 ? p.max_steps : per_epoch * p.epochs;

  torch::optim::AdamW optimizer(model.parameters(), torch::optim::AdamWOptions(p.lr).betas({p.beta1_high, p.beta2}).weight_decay(p.weight_decay));
  train::TrainingStateRefs refs;
  refs.modules = {{"detmodel", &model}};
  refs.optimizer = &optimizer;
  DetectTrainResult result;
  result.steps = total;
  std::int64_t start = 0;
  if (resume)
    if (const auto info = train::restore_newest(run, refs, config_hash)) {
      start = result.resumed_from = info->step;
      log::info("resuming at step " + std::to_string(start) + " of " + std::to_string(total));
    }
  if (hooks.model_ready) hooks.model_ready(model);
  std::optional<train::JsonlLog> log_file;
  if (run.writer()) log_file.emplace(run.log_file(), result.resumed_from >= 0 ? std::optional<std::int64_t>(start) : std::nullopt);
  const bool sampling = config.augment_enabled && config.gt_sampling.enabled;
  const GtDatabase database = sampling ? build_gt_database(frames, config) : GtDatabase{};

  Progress progress("psa-detect", static_cast<std::size_t>(std::max<std::int64_t>(0, total - start)), progress_mode_for(quiet || !run.writer()));
  std::vector<std::size_t> order;
  std::int64_t cached_epoch = -1;
  model.train();
  for (std::int64_t step = start; step < total; ++step) {
    const Clock::time_point step_start = Clock::now();
    const std::int64_t epoch = step / per_epoch, batch_in_epoch = step % per_epoch;
    if (epoch != cached_epoch) order = train::epoch_order(n, p.seed, 0xDE7EC7, epoch), cached_epoch = epoch;
    const bool frozen = step < p.warmup_steps;
    set_backbone_frozen(model, frozen);
    const std::size_t global_first = static_cast<std::size_t>(batch_in_epoch) * global_batch;
    const std::size_t first = global_first + static_cast<std::size_t>(collectives.rank()) * static_cast<std::size_t>(p.batch_size);
    const std::vector<DetectionSample> samples = load_batch(frames, order, global_first, first, step, config, sampling ? &database : nullptr);
    const double load_ms = ms_since(step_start);
    const DetectStep r = train_step(model, optimizer, samples, step, total, p, device, collectives, hooks, frames[order[first % n]].ref.id);
    result.last_loss = r.loss_value;

    const std::int64_t done = step + 1;
    if (done % p.log_every == 0 || done == total) {
      nlohmann::json record = log_record(r, done, epoch, frozen, collectives);
      record["load_ms"] = load_ms;
      record["step_ms"] = ms_since(step_start);
      if (log_file) log_file->append(record);
    }
    if (run.writer() && (done == total || (p.checkpoint_every > 0 ? done % p.checkpoint_every == 0 : done % per_epoch == 0)))
      write_checkpoint(run, refs, config_hash, p, done, per_epoch);
    char status[96];
    std::snprintf(status, sizeof status, "loss %.4f lr %.3g", r.loss_value, r.lr);
    progress.set_status(status);
    progress.advance();
  }
  progress.finish();
  set_backbone_frozen(model, false);
  // Export from a CPU copy: an archive keeps each tensor's device, and prediction may run without a GPU.
  model.eval();
  model.to(c10::Device(c10::kCPU));
  if (run.writer()) save_detection_model(model, run.export_file("model.pt"));
  model.to(device);
  return result;
}

std::vector<data::KittiObject> predict_objects(DetectionModelImpl& model, const DetectionSample& sample, const data::KittiCalib& calib,
                                               const DetectPredictParams& params, const c10::Device& device) {
  at::NoGradGuard no_grad;
  model.eval();
  const VoxelBatch batch = make_voxel_batch({&sample.voxels}, at::TensorOptions().dtype(at::kFloat).device(device));
  if (batch.tensor.rows() == 0) return {};
  // The heat maps over the whole map, the regression only at the peaks decoding keeps.
  const DetectionFeatures features = model.forward_features(batch);
  const at::Tensor trunk = features.trunk[0];
  const std::vector<Detection> found = decode_centers(
      features.logits[0], [&](const at::Tensor& cells) { return model.regression_at(trunk, cells); }, model.config().grid, params.top_k, params.min_score);
  std::vector<data::KittiObject> objects;
  for (int c = 0; c < model.config().num_classes(); ++c) {
    std::vector<Box3D> boxes;
    std::vector<double> scores;
    for (const Detection& d : found)
      if (d.cls == c) {
        boxes.push_back(d.box);
        scores.push_back(d.score);
      }
    for (const std::size_t k : bev_nms(boxes, scores, params.nms_iou)) {
      data::KittiObject o;
      o.type = model.config().classes[static_cast<std::size_t>(c)];
      o.truncation = -1;
      o.occlusion = -1;
      o = data::box_to_kitti_object(boxes[k], calib, o);
      const auto image_box = data::project_to_image_box(o, calib, params.image_width, params.image_height);
      if (!image_box) continue;  // outside the image: KITTI scores only what the camera sees
      o.bbox = *image_box;
      o.alpha = wrap_angle(o.rotation_y - std::atan2(o.x, o.z));
      o.score = scores[k];
      objects.push_back(o);
    }
  }
  std::stable_sort(objects.begin(), objects.end(), [](const data::KittiObject& a, const data::KittiObject& b) { return *a.score > *b.score; });
  return objects;
}

}  // namespace psa::trainer::det
