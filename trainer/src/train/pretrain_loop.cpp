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

PretrainResult run_pretraining(const PretrainConfig& config, const PretrainDataPaths& paths, const RunDirectory& run,
                               const Collectives& collectives, const PretrainRunOptions& options, const PretrainHooks& hooks) {
  config.validate();
  const bool writer = collectives.rank() == 0 && run.writer();
  const c10::Device device = resolve_device(config.run.device);
  set_compute_threads(config.run.threads);

  const PretrainDataset dataset(paths, config.data);
  PretrainLoaderParams loader_params;
  loader_params.batch_size = config.optim.batch_size;
  loader_params.rank = collectives.rank();
  loader_params.world_size = collectives.world_size();
  loader_params.workers = config.run.workers;
  loader_params.prefetch_batches = config.run.prefetch_batches;
  loader_params.epochs = config.optim.max_steps > 0 ? 0 : config.optim.epochs;
  const std::int64_t iters_per_epoch = [&] {
    PretrainLoaderParams probe = loader_params;
    probe.workers = 0;  // no threads: only the epoch length is needed before the start position is known
    return PretrainLoader(dataset, probe).iters_per_epoch();
  }();

  PretrainResult result;
  result.total_steps = config.optim.max_steps > 0 ? config.optim.max_steps : config.optim.epochs * iters_per_epoch;
  CosineScheduleParams schedule_params;
  schedule_params.base_lr = config.optim.sgd.lr;
  schedule_params.eta_min_ratio = config.optim.eta_min_ratio;
  schedule_params.total_steps = result.total_steps;
  schedule_params.steps_per_epoch = iters_per_epoch;
  schedule_params.warmup_steps = config.optim.warmup_steps;
  schedule_params.stepping = parse_schedule_stepping(config.optim.schedule);
  const CosineSchedule schedule(schedule_params);

  at::manual_seed(config.run.seed);
  PretrainModel model(config.model);
  model->to(device);
  const std::vector<at::Tensor> parameters = model->trainable_parameters();
  const std::unique_ptr<torch::optim::SGD> optimizer = make_sgd(parameters, config.optim.sgd);
  TrainingStateRefs refs;
  refs.modules = {{"model", model.get()}};
  refs.optimizer = optimizer.get();

  const std::string config_yaml = config.to_yaml();
  const std::uint64_t config_hash = config.trajectory_hash();
  std::int64_t step = 0, epoch = 0, batch_in_epoch = 0;
  if (options.resume) {
    if (const auto info = resume_from_newest(run, refs, config_hash, config_yaml)) {
      step = result.resumed_from = info->step;
      epoch = info->epoch;
      batch_in_epoch = info->batch_in_epoch;
      log::info("resuming at step " + std::to_string(step) + " (epoch " + std::to_string(epoch) + ", batch " +
                std::to_string(batch_in_epoch) + ")");
    }
  }
  if (result.resumed_from < 0 && !config.run.init_from.empty()) {
    // A warm start: the model state only; optimiser momentum, schedule, step and data order are this run's own.
    const std::filesystem::path source = init_checkpoint(config.run.init_from);
    TrainingStateRefs model_only;
    model_only.modules = refs.modules;
    model_only.restore_generators = false;
    const TrainingStateInfo from = restore_training_state(source, model_only);
    const auto method = from.extra.find("method");
    log::info("model initialised from " + source.string() + " (step " + std::to_string(from.step) +
              (method != from.extra.end() ? ", method " + method->second : std::string()) + ")");
  }
  if (writer) run.write_config(config_yaml);
  std::optional<JsonlLog> log_file;
  if (writer) log_file.emplace(run.log_file(), result.resumed_from >= 0 ? std::optional<std::int64_t>(step) : std::nullopt);
  if (hooks.model_ready) hooks.model_ready(*model);

  auto save = [&](std::int64_t at_step) {
    if (!writer) return;
    TrainingStateInfo info;
    info.step = at_step;
    info.epoch = epoch;
    info.batch_in_epoch = batch_in_epoch;
    info.seed = config.run.seed;
    info.config_hash = config_hash;
    info.extra["method"] = config.method;
    run.write_checkpoint(at_step, serialize_training_state(refs, info), config.run.keep_checkpoints);
  };

  loader_params.start_epoch = epoch;
  loader_params.start_batch = batch_in_epoch;
  PretrainLoader loader(dataset, loader_params);
  const double clip = config.optim.grad_clip;
  Progress progress("psa-train", static_cast<std::size_t>(std::max<std::int64_t>(result.total_steps - step, 0)),
                    writer ? progress_mode_for(options.quiet) : ProgressMode::silent);
  model->train();
  std::int64_t last_saved = step, steps_here = 0;
  const auto started = Clock::now();
  while (step < result.total_steps) {
    if (options.stop_after_steps > 0 && step >= options.stop_after_steps) break;
    if (options.stop_requested && options.stop_requested->load()) break;
    const auto t0 = Clock::now();
    std::optional<PretrainBatch> batch = loader.next();
    if (!batch) break;  // the loader's epochs ran out (only without max_steps, where they match total_steps)
    const auto t1 = Clock::now();
    optimizer->zero_grad();
    PretrainStepOutput out = model->forward(*batch, collectives);
    const auto t2 = Clock::now();
    if (!std::isfinite(out.loss_total))
      throw Error("loss is not finite at step " + std::to_string(step + 1) + " (" + std::to_string(out.loss_total) + ")",
                  {"", frames_of(*batch)});
    if (hooks.before_backward) hooks.before_backward();
    out.loss.backward();
    if (hooks.after_backward) hooks.after_backward();
    const auto t3 = Clock::now();
    const double grad_norm = clip_gradient_norm(parameters, clip);
    if (!std::isfinite(grad_norm))
      throw Error("gradient norm is not finite at step " + std::to_string(step + 1), {"", frames_of(*batch)});
    const double lr = schedule.lr_at(step);
    set_learning_rate(*optimizer, lr);
    optimizer->step();
    model->after_step(out, collectives);
    const auto t4 = Clock::now();
    ++step;
    ++steps_here;
    epoch = batch->epoch;
    batch_in_epoch = batch->batch_in_epoch + 1;
    if (batch_in_epoch == iters_per_epoch) {
      ++epoch;
      batch_in_epoch = 0;
    }
    result.last_loss = out.loss_total;

    const bool last = step == result.total_steps || step == options.stop_after_steps;
    if (log_file && (step % config.run.log_every == 0 || last)) {
      nlohmann::json record = {{"step", step},
                               {"epoch", batch->epoch},
                               {"batch", batch->batch_in_epoch},
                               {"lr", lr},
                               {"loss", out.loss_total},
                               {"loss_contrastive", out.loss_contrastive},
                               {"loss_box", out.loss_box},
                               {"loss_delta", out.loss_delta},
                               {"accuracy", out.accuracy},
                               {"cos_positive", out.positive_cosine},
                               {"cos_negative", out.negative_cosine},
                               {"grad_norm", grad_norm},
                               {"ms_data", ms_between(t0, t1)},
                               {"ms_forward", ms_between(t1, t2)},
                               {"ms_backward", ms_between(t2, t3)},
                               {"ms_step", ms_between(t3, t4)},
                               {"ms_load", batch->load_ms},
                               {"scenes", batch->scenes()},
                               {"voxels_query", out.query_voxels},
                               {"voxels_key", out.key_voxels},
                               {"clusters", out.segments},
                               {"foreground_voxels", out.foreground_voxels},
                               {"replacements", batch->replacements},
                               {"skipped_bad", batch->skipped_bad}};
      if (model->config().queue_size > 0) {
        const EmbeddingSpread spread = model->queue_spread();
        record["queue_cosine"] = spread.mean_cosine;
        record["queue_rank"] = spread.effective_rank;
      }
      log_file->append(record);
    }
    progress.set_status(format_status(out, lr));
    progress.advance();
    if (config.run.checkpoint_every > 0 && step % config.run.checkpoint_every == 0) {
      save(step);
      last_saved = step;
    }
  }
  progress.finish();
  if (step != last_saved || (result.resumed_from < 0 && step == 0)) save(step);
  const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
  result.steps = step;
  result.steps_per_second = seconds > 0 ? static_cast<double>(steps_here) / seconds : 0;
  result.skipped_frames = static_cast<std::int64_t>(dataset.skipped_at_open().size()) + dataset.skipped_at_load();
  result.finished = step >= result.total_steps;
  if (result.finished && writer) {
    result.backbone = run.export_file("backbone.pt");
    save_checkpoint(*model->backbone(), result.backbone);
  }
  return result;
}

}  // namespace psa::trainer::train
