#include "psa/trainer/train/pretrain_loop.hpp"

#include <ATen/Context.h>
#include <ATen/detail/CUDAHooksInterface.h>
#include <torch/optim/sgd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/data/pretrain_loader.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/train/gradient_clipping.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "psa/trainer/train/lr_schedule.hpp"
#include "psa/trainer/train/training_state.hpp"

namespace psa::trainer::train {
namespace {

using Clock = std::chrono::steady_clock;

double ms_between(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

std::string frames_of(const PretrainBatch& batch) {
  std::string out;
  for (const auto& id : batch.frame_id) out += (out.empty() ? "" : ", ") + id;
  return out;
}

std::string format_status(const PretrainStepOutput& out, double lr) {
  char text[160];
  std::snprintf(text, sizeof text, "loss %.4f (nce %.4f box %.4f) acc %.2f lr %.4g", out.loss_total, out.loss_contrastive, out.loss_box,
                out.accuracy, lr);
  return text;
}

// The newest checkpoint of `run` that reads and fits; nullopt when there is none. A checkpoint of another
// configuration is a usage error rather than a fallback, so a resume never silently starts another experiment.
std::optional<TrainingStateInfo> resume_from_newest(const RunDirectory& run, const TrainingStateRefs& refs, std::uint64_t config_hash,
                                                    const std::string& config_yaml) {
  for (const auto& file : run.resume_candidates()) {
    TrainingStateInfo info;
    try {
      info = read_training_state_info(file);
    } catch (const Error& e) {
      log::warn("skipping unreadable checkpoint: " + std::string(e.what()));
      continue;
    }
    if (info.config_hash != config_hash) {
      std::string differences;
      if (const auto stored = run.stored_config())
        for (const auto& line : config_differences(*stored, config_yaml)) differences += "\n  " + line;
      throw UsageError("cannot resume: the run was started with another configuration" +
                           (differences.empty() ? std::string(" (hash differs)") : ":" + differences),
                       {file.string(), ""});
    }
    try {
      return restore_training_state(file, refs);
    } catch (const Error& e) {
      log::warn("skipping checkpoint that does not restore: " + std::string(e.what()));
    }
  }
  return std::nullopt;
}

// run.init_from names a checkpoint file or a run folder (then its last.ckpt, else its newest step checkpoint).
std::filesystem::path init_checkpoint(const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path path(name);
  std::error_code ec;
  if (!fs::exists(path, ec)) throw UsageError("run.init_from: " + name + " does not exist");
  if (!fs::is_directory(path, ec)) return path;
  const RunDirectory source(path, {/*resume=*/true, /*writer=*/false});
  const std::vector<fs::path> candidates = source.resume_candidates();
  if (candidates.empty()) throw UsageError("run.init_from: the run folder " + name + " holds no checkpoint (checkpoints/*.ckpt)");
  return candidates.front();
}

}  // namespace

c10::Device resolve_device(const std::string& name) {
  if (name == "cpu") return c10::Device(c10::kCPU);
  if (name.rfind("cuda", 0) != 0) throw UsageError("device '" + name + "' is not cpu, cuda or cuda:N");
  const auto& cuda = at::detail::getCUDAHooks();
  if (!cuda.hasCUDA()) throw UsageError("device '" + name + "' asked for, but this build or machine has no CUDA device");
  const c10::Device device(name);
  if (device.has_index() && device.index() >= cuda.getNumGPUs())
    throw UsageError("device '" + name + "' asked for, but only " + std::to_string(cuda.getNumGPUs()) + " CUDA device(s) exist");
  return device;
}

namespace {

PretrainLoaderParams loader_params_of(const PretrainConfig& config, const Collectives& collectives) {
  PretrainLoaderParams p;
  p.batch_size = config.optim.batch_size;
  p.rank = collectives.rank();
  p.world_size = collectives.world_size();
  p.workers = config.run.workers;
  p.prefetch_batches = config.run.prefetch_batches;
  p.epochs = config.optim.max_steps > 0 ? 0 : config.optim.epochs;
  return p;
}

// Batches per epoch for this rank; a loader without threads suffices before the start position is known.
std::int64_t epoch_length(const PretrainDataset& dataset, PretrainLoaderParams params) {
  params.workers = 0;
  return PretrainLoader(dataset, params).iters_per_epoch();
}

CosineSchedule schedule_of(const PretrainConfig& config, std::int64_t total_steps, std::int64_t iters_per_epoch) {
  CosineScheduleParams p;
  p.base_lr = config.optim.sgd.lr;
  p.eta_min_ratio = config.optim.eta_min_ratio;
  p.total_steps = total_steps;
  p.steps_per_epoch = iters_per_epoch;
  p.warmup_steps = config.optim.warmup_steps;
  p.stepping = parse_schedule_stepping(config.optim.schedule);
  return CosineSchedule(p);
}

// Wall-clock marks of one step: before the batch, after it arrived, after forward, after backward, after update.
struct StepTimes {
  Clock::time_point start, loaded, forward, backward, updated;
};

// One optimisation step's outcome, for the log and the progress line.
struct StepRecord {
  std::int64_t step = 0;
  const PretrainBatch* batch = nullptr;
  PretrainStepOutput out;
  double grad_norm = 0, lr = 0;
  StepTimes times;
};

nlohmann::json log_record(const StepRecord& r) {
  const PretrainBatch& batch = *r.batch;
  const PretrainStepOutput& out = r.out;
  return {{"step", r.step},
          {"epoch", batch.epoch},
          {"batch", batch.batch_in_epoch},
          {"lr", r.lr},
          {"loss", out.loss_total},
          {"loss_contrastive", out.loss_contrastive},
          {"loss_box", out.loss_box},
          {"loss_delta", out.loss_delta},
          {"accuracy", out.accuracy},
          {"cos_positive", out.positive_cosine},
          {"cos_negative", out.negative_cosine},
          {"grad_norm", r.grad_norm},
          {"ms_data", ms_between(r.times.start, r.times.loaded)},
          {"ms_forward", ms_between(r.times.loaded, r.times.forward)},
          {"ms_backward", ms_between(r.times.forward, r.times.backward)},
          {"ms_step", ms_between(r.times.backward, r.times.updated)},
          {"ms_load", batch.load_ms},
          {"scenes", batch.scenes()},
          {"voxels_query", out.query_voxels},
          {"voxels_key", out.key_voxels},
          {"clusters", out.segments},
          {"foreground_voxels", out.foreground_voxels},
          {"replacements", batch.replacements},
          {"skipped_bad", batch.skipped_bad}};
}

// The state of one pretraining run in this process: data, model, optimiser, schedule and position.
class PretrainRun {
 public:
  PretrainRun(const PretrainConfig& config, const PretrainDataPaths& paths, const RunDirectory& run, const Collectives& collectives,
              const PretrainRunOptions& options, const PretrainHooks& hooks)
      : config_(config), run_(run), collectives_(collectives), options_(options), hooks_(hooks),
        writer_(collectives.rank() == 0 && run.writer()), device_(resolve_device(config.run.device)),
        dataset_((set_compute_threads(config.run.threads), PretrainDataset(paths, config.data))),
        loader_params_(loader_params_of(config, collectives)), iters_per_epoch_(epoch_length(dataset_, loader_params_)),
        total_steps_(config.optim.max_steps > 0 ? config.optim.max_steps : config.optim.epochs * iters_per_epoch_),
        schedule_(schedule_of(config, total_steps_, iters_per_epoch_)), model_((at::manual_seed(config.run.seed), config.model)),
        config_yaml_(config.to_yaml()), config_hash_(config.trajectory_hash()) {
    model_->to(device_);
    parameters_ = model_->trainable_parameters();
    optimizer_ = make_sgd(parameters_, config.optim.sgd);
    refs_.modules = {{"model", model_.get()}};
    refs_.optimizer = optimizer_.get();
  }

  PretrainResult run() {
    result_.total_steps = total_steps_;
    restore_or_initialise();
    if (writer_) run_.write_config(config_yaml_);
    if (writer_) log_.emplace(run_.log_file(), result_.resumed_from >= 0 ? std::optional<std::int64_t>(step_) : std::nullopt);
    if (hooks_.model_ready) hooks_.model_ready(*model_);
    train_until_done();
    finish();
    return result_;
  }

 private:
  // Continue from the newest checkpoint (--resume), else warm-start the model from run.init_from if given.
  void restore_or_initialise() {
    if (options_.resume) {
      if (const auto info = resume_from_newest(run_, refs_, config_hash_, config_yaml_)) {
        step_ = result_.resumed_from = info->step;
        epoch_ = info->epoch;
        batch_in_epoch_ = info->batch_in_epoch;
        log::info("resuming at step " + std::to_string(step_) + " (epoch " + std::to_string(epoch_) + ", batch " +
                  std::to_string(batch_in_epoch_) + ")");
      }
    }
    if (result_.resumed_from >= 0 || config_.run.init_from.empty()) return;
    // A warm start: the model state only; optimiser momentum, schedule, step and data order are this run's own.
    const std::filesystem::path source = init_checkpoint(config_.run.init_from);
    TrainingStateRefs model_only;
    model_only.modules = refs_.modules;
    model_only.restore_generators = false;
    const TrainingStateInfo from = restore_training_state(source, model_only);
    const auto method = from.extra.find("method");
    log::info("model initialised from " + source.string() + " (step " + std::to_string(from.step) +
              (method != from.extra.end() ? ", method " + method->second : std::string()) + ")");
  }

  void save(std::int64_t at_step) const {
    if (!writer_) return;
    TrainingStateInfo info;
    info.step = at_step;
    info.epoch = epoch_;
    info.batch_in_epoch = batch_in_epoch_;
    info.seed = config_.run.seed;
    info.config_hash = config_hash_;
    info.extra["method"] = config_.method;
    run_.write_checkpoint(at_step, serialize_training_state(refs_, info), config_.run.keep_checkpoints);
  }

  void train_until_done() {
    loader_params_.start_epoch = epoch_;
    loader_params_.start_batch = batch_in_epoch_;
    PretrainLoader loader(dataset_, loader_params_);
    Progress progress("psa-train", static_cast<std::size_t>(std::max<std::int64_t>(total_steps_ - step_, 0)),
                      writer_ ? progress_mode_for(options_.quiet) : ProgressMode::silent);
    model_->train();
    last_saved_ = step_;
    started_ = Clock::now();
    while (step_ < total_steps_) {
      if (options_.stop_after_steps > 0 && step_ >= options_.stop_after_steps) break;
      if (options_.stop_requested && options_.stop_requested->load()) break;
      StepRecord record;
      record.times.start = Clock::now();
      std::optional<PretrainBatch> batch = loader.next();
      if (!batch) break;  // the loader's epochs ran out (only without max_steps, where they match total_steps)
      record.batch = &*batch;
      train_step(record);
      after_step(record, progress);
    }
    progress.finish();
  }

  // Forward, backward, clipping and the update for the batch in `r`, with the checks that name its frames.
  void train_step(StepRecord& r) {
    r.times.loaded = Clock::now();
    optimizer_->zero_grad();
    r.out = model_->forward(*r.batch, collectives_);
    r.times.forward = Clock::now();
    if (!std::isfinite(r.out.loss_total))
      throw Error("loss is not finite at step " + std::to_string(step_ + 1) + " (" + std::to_string(r.out.loss_total) + ")",
                  {"", frames_of(*r.batch)});
    if (hooks_.before_backward) hooks_.before_backward();
    r.out.loss.backward();
    if (hooks_.after_backward) hooks_.after_backward();
    r.times.backward = Clock::now();
    r.grad_norm = clip_gradient_norm(parameters_, config_.optim.grad_clip);
    if (!std::isfinite(r.grad_norm))
      throw Error("gradient norm is not finite at step " + std::to_string(step_ + 1), {"", frames_of(*r.batch)});
    r.lr = schedule_.lr_at(step_);
    set_learning_rate(*optimizer_, r.lr);
    optimizer_->step();
    model_->after_step(r.out, collectives_);
    r.times.updated = Clock::now();
  }

  // Position, log line, progress and the periodic checkpoint after a step.
  void after_step(StepRecord& r, Progress& progress) {
    r.step = ++step_;
    ++steps_here_;
    epoch_ = r.batch->epoch;
    batch_in_epoch_ = r.batch->batch_in_epoch + 1;
    if (batch_in_epoch_ == iters_per_epoch_) {
      ++epoch_;
      batch_in_epoch_ = 0;
    }
    result_.last_loss = r.out.loss_total;
    const bool last = step_ == total_steps_ || step_ == options_.stop_after_steps;
    if (log_ && (step_ % config_.run.log_every == 0 || last)) {
      nlohmann::json record = log_record(r);
      if (model_->config().queue_size > 0) {
        const EmbeddingSpread spread = model_->queue_spread();
        record["queue_cosine"] = spread.mean_cosine;
        record["queue_rank"] = spread.effective_rank;
      }
      log_->append(record);
    }
    progress.set_status(format_status(r.out, r.lr));
    progress.advance();
    if (config_.run.checkpoint_every > 0 && step_ % config_.run.checkpoint_every == 0) {
      save(step_);
      last_saved_ = step_;
    }
  }

  // The final checkpoint, the result and, for a finished run, backbone.pt.
  void finish() {
    if (step_ != last_saved_ || (result_.resumed_from < 0 && step_ == 0)) save(step_);
    const double seconds = std::chrono::duration<double>(Clock::now() - started_).count();
    result_.steps_per_second = seconds > 0 ? static_cast<double>(steps_here_) / seconds : 0;
    result_.steps = step_;
    result_.skipped_frames = static_cast<std::int64_t>(dataset_.skipped_at_open().size()) + dataset_.skipped_at_load();
    result_.finished = step_ >= total_steps_;
    if (result_.finished && writer_) {
      result_.backbone = run_.export_file("backbone.pt");
      save_checkpoint(*model_->backbone(), result_.backbone);
    }
  }

  const PretrainConfig& config_;
  const RunDirectory& run_;
  const Collectives& collectives_;
  const PretrainRunOptions& options_;
  const PretrainHooks& hooks_;
  const bool writer_;
  const c10::Device device_;
  const PretrainDataset dataset_;
  PretrainLoaderParams loader_params_;
  const std::int64_t iters_per_epoch_, total_steps_;
  const CosineSchedule schedule_;
  PretrainModel model_;
  std::vector<at::Tensor> parameters_;
  std::unique_ptr<torch::optim::SGD> optimizer_;
  TrainingStateRefs refs_;
  const std::string config_yaml_;
  const std::uint64_t config_hash_;
  std::optional<JsonlLog> log_;
  PretrainResult result_;
  std::int64_t step_ = 0, epoch_ = 0, batch_in_epoch_ = 0, last_saved_ = 0, steps_here_ = 0;
  Clock::time_point started_;  // first step of this process
};

}  // namespace

PretrainResult run_pretraining(const PretrainConfig& config, const PretrainDataPaths& paths, const RunDirectory& run,
                               const Collectives& collectives, const PretrainRunOptions& options, const PretrainHooks& hooks) {
  config.validate();
  return PretrainRun(config, paths, run, collectives, options, hooks).run();
}

}  // namespace psa::trainer::train
