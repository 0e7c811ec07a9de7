#include "psa/trainer/seg/finetune.hpp"

#include <ATen/ATen.h>
#include <torch/nn/module.h>
#include <torch/optim/sgd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>

#include <nlohmann/json.hpp>

#include "psa/augment/random.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/trainer/sparse_tensor.hpp"
#include "psa/trainer/train/gradient_clipping.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "psa/trainer/train/lr_schedule.hpp"
#include "psa/trainer/train/epoch_order.hpp"
#include "psa/trainer/train/training_state.hpp"

namespace psa::trainer::seg {

void FinetuneParams::validate() const {
  if (epochs < 1) throw UsageError("train.epochs must be >= 1, got " + std::to_string(epochs));
  if (batch_size < 1) throw UsageError("train.batch_size must be >= 1, got " + std::to_string(batch_size));
  if (max_steps < 0) throw UsageError("train.max_steps must be >= 0, got " + std::to_string(max_steps));
  if (checkpoint_every < 0) throw UsageError("train.checkpoint_every must be >= 0, got " + std::to_string(checkpoint_every));
  if (log_every < 1) throw UsageError("train.log_every must be >= 1, got " + std::to_string(log_every));
  if (!std::isfinite(grad_clip)) throw UsageError("train.grad_clip must be finite, got " + std::to_string(grad_clip));
  sgd.validate();
}

std::int64_t steps_per_epoch(std::size_t frames, int batch_size) {
  if (batch_size < 1) throw UsageError("batch size must be >= 1, got " + std::to_string(batch_size));
  return static_cast<std::int64_t>((frames + static_cast<std::size_t>(batch_size) - 1) / static_cast<std::size_t>(batch_size));
}

namespace {

using Clock = std::chrono::steady_clock;

void check_inputs(const SegModelImpl& model, const FinetuneInputs& inputs) {
  inputs.train.validate();
  if (inputs.map == nullptr) throw UsageError("fine-tuning needs a learning map");
  if (inputs.frames.empty()) throw UsageError("the labelled split has no frames; raise --labels-percent or check --dataset");
  if (model.config().num_classes != inputs.map->num_classes())
    throw UsageError("model has " + std::to_string(model.config().num_classes) + " classes, the " + inputs.map->dataset() +
                     " learning map " + std::to_string(inputs.map->num_classes()));
}

// The frames of one step on this rank, augmented, with their voxel labels in batch order.
struct LoadedBatch {
  std::vector<SegSample> samples;
  std::vector<std::int64_t> labels;
  std::int64_t points = 0;
};

// This rank's block of the global batch `batch_in_epoch` of the epoch order. A block past the end of a short last
// batch wraps to the epoch's first frames, so every rank has frames to take part in the collectives; one process
// never wraps. Augmentation seeds depend on the step and the frame's slot in the global batch only.
LoadedBatch load_batch(const FinetuneInputs& inputs, const std::vector<std::size_t>& order, std::int64_t step, std::int64_t batch_in_epoch,
                       int rank, std::size_t global_batch) {
  const FinetuneParams& p = inputs.train;
  const std::size_t n = inputs.frames.size();
  const std::size_t global_first = static_cast<std::size_t>(batch_in_epoch) * global_batch;
  const std::size_t first = global_first + static_cast<std::size_t>(rank) * static_cast<std::size_t>(p.batch_size);
  const std::size_t last = first < n ? std::min(n, first + static_cast<std::size_t>(p.batch_size)) : first + 1;
  LoadedBatch out;
  for (std::size_t slot = first; slot < last; ++slot) {
    const data::FrameRef& ref = inputs.frames[order[slot % n]];
    const data::Frame frame = data::read_frame(ref);
    const std::uint64_t seed = augment::mix_seed(augment::mix_seed(p.seed, static_cast<std::uint64_t>(step)), slot - global_first);
    try {
      out.samples.push_back(make_training_sample(frame, *inputs.map, inputs.data, seed));
    } catch (const Error& e) {
      throw e.with_context({ref.points.string(), ref.id});
    }
    out.points += static_cast<std::int64_t>(out.samples.back().source_point.size());
  }
  for (const SegSample& s : out.samples) out.labels.insert(out.labels.end(), s.voxel_label.begin(), s.voxel_label.end());
  return out;
}

// What one step reports.
struct StepReport {
  double loss = 0, cross_entropy = 0, lovasz = 0, grad_norm = 0, lr = 0;
};

// Forward, loss, backward, clipping and the SGD update of one loaded batch.
StepReport train_step(SegModelImpl& model, const LoadedBatch& loaded, torch::optim::SGD& optimizer, const train::CosineSchedule& schedule,
                      std::int64_t step, const FinetuneInputs& inputs, const c10::Device& device, const FinetuneHooks& hooks) {
  std::vector<const Voxelization*> voxels;
  for (const SegSample& s : loaded.samples) voxels.push_back(&s.voxels);
  const VoxelBatch batch = make_voxel_batch(voxels, at::TensorOptions().dtype(at::kFloat).device(device));
  // from_blob only views the labels; the copy to `device` owns its own storage.
  const at::Tensor label_tensor = at::from_blob(const_cast<std::int64_t*>(loaded.labels.data()), {static_cast<std::int64_t>(loaded.labels.size())},
                                                at::kLong)
                                      .to(device, /*non_blocking=*/false, /*copy=*/true);
  optimizer.zero_grad();
  const at::Tensor logits = model.forward(batch.tensor);
  const SegLoss loss = segmentation_loss(logits, label_tensor, inputs.loss);
  StepReport r;
  r.loss = loss.total.item<double>();
  if (!std::isfinite(r.loss))
    throw Error("non-finite loss " + std::to_string(r.loss) + " at step " + std::to_string(step + 1) + " (frames " +
                loaded.samples.front().frame_id + " ...); lower train.lr or check the input for extreme coordinates");
  if (hooks.before_backward) hooks.before_backward();
  loss.total.backward();
  if (hooks.after_backward) hooks.after_backward();
  r.grad_norm = train::clip_gradient_norm(model.parameters(), inputs.train.grad_clip);
  r.lr = schedule.lr_at(step);
  train::set_learning_rate(optimizer, r.lr);
  optimizer.step();
  r.cross_entropy = loss.cross_entropy.item<double>();
  r.lovasz = loss.lovasz.item<double>();
  return r;
}

void write_checkpoint(const train::RunDirectory& run, const train::TrainingStateRefs& refs, const FinetuneInputs& inputs,
                      std::int64_t done, std::int64_t per_epoch) {
  train::TrainingStateInfo info;
  info.step = done;
  info.epoch = done / per_epoch;
  info.batch_in_epoch = done % per_epoch;
  info.seed = inputs.train.seed;
  info.config_hash = inputs.config_hash;
  info.extra["tool"] = "psa-finetune";
  run.write_checkpoint(done, train::serialize_training_state(refs, info), inputs.train.keep_checkpoints);
}

}  // namespace

FinetuneResult run_finetune(SegModelImpl& model, const train::RunDirectory& run, const FinetuneInputs& inputs,
                            const c10::Device& device, bool resume, const Collectives& collectives, const FinetuneHooks& hooks) {
  check_inputs(model, inputs);
  const FinetuneParams& p = inputs.train;
  const std::size_t n = inputs.frames.size();
  const bool writer = run.writer() && collectives.rank() == 0;
  const std::size_t global_batch = static_cast<std::size_t>(p.batch_size) * static_cast<std::size_t>(collectives.world_size());
  const std::int64_t per_epoch = steps_per_epoch(n, static_cast<int>(global_batch));
  const std::int64_t total = p.max_steps > 0 ? p.max_steps : per_epoch * p.epochs;
  train::CosineScheduleParams schedule_params;
  schedule_params.base_lr = p.sgd.lr;
  schedule_params.eta_min_ratio = p.eta_min_ratio;
  schedule_params.total_steps = total;
  schedule_params.steps_per_epoch = per_epoch;
  const train::CosineSchedule schedule(schedule_params);
  std::unique_ptr<torch::optim::SGD> optimizer = train::make_sgd(model.parameters(), p.sgd);
  train::TrainingStateRefs refs;
  refs.modules = {{"segmodel", &model}};
  refs.optimizer = optimizer.get();

  FinetuneResult result;
  result.steps = total;
  std::int64_t start = 0;
  if (resume) {
    if (const auto info = train::restore_newest(run, refs, inputs.config_hash)) {
      start = result.resumed_from = info->step;
      log::info("resuming at step " + std::to_string(start) + " of " + std::to_string(total));
    }
  }
  if (hooks.model_ready) hooks.model_ready(model);
  std::optional<train::JsonlLog> log_file;
  if (writer) log_file.emplace(run.log_file(), result.resumed_from >= 0 ? std::optional<std::int64_t>(start) : std::nullopt);

  Progress progress("finetune", static_cast<std::size_t>(std::max<std::int64_t>(0, total - start)), progress_mode_for(inputs.quiet || !writer));
  std::int64_t cached_epoch = -1;
  std::vector<std::size_t> order;
  model.train();
  for (std::int64_t step = start; step < total; ++step) {
    const Clock::time_point step_start = Clock::now();
    const std::int64_t epoch = step / per_epoch, batch_in_epoch = step % per_epoch;
    if (epoch != cached_epoch) order = train::epoch_order(n, p.seed, 0x5E6F17E, epoch), cached_epoch = epoch;
    const LoadedBatch loaded = load_batch(inputs, order, step, batch_in_epoch, collectives.rank(), global_batch);
    const double load_ms = ms_since(step_start);
    const StepReport r = train_step(model, loaded, *optimizer, schedule, step, inputs, device, hooks);
    result.last_loss = r.loss;

    const std::int64_t done = step + 1;
    if (log_file && (done % p.log_every == 0 || done == total))
      log_file->append({{"step", done}, {"epoch", epoch}, {"lr", r.lr}, {"loss", r.loss}, {"cross_entropy", r.cross_entropy},
                        {"lovasz", r.lovasz}, {"grad_norm", r.grad_norm}, {"frames", static_cast<std::int64_t>(loaded.samples.size())},
                        {"points", loaded.points}, {"voxels", static_cast<std::int64_t>(loaded.labels.size())}, {"load_ms", load_ms},
                        {"step_ms", ms_since(step_start)}});
    const bool epoch_end = (done % per_epoch) == 0;
    if (writer && (done == total || (p.checkpoint_every > 0 ? done % p.checkpoint_every == 0 : epoch_end)))
      write_checkpoint(run, refs, inputs, done, per_epoch);
    char status[96];
    std::snprintf(status, sizeof status, "loss %.4f lr %.4g", r.loss, r.lr);
    progress.set_status(status);
    progress.advance();
  }
  progress.finish();

  // Export from a CPU copy: archives keep each tensor's device, and psa-eval may run where there is no GPU.
  model.eval();
  model.to(c10::Device(c10::kCPU));
  if (writer) save_seg_model(model, run.export_file("model.pt"));
  model.to(device);
  return result;
}

}  // namespace psa::trainer::seg
