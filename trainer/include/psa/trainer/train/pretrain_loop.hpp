#pragma once
// The pretraining loop of psa-train (docs/training.md): builds the model and the data loader from a resolved
// PretrainConfig, optionally resumes from the run folder's newest readable checkpoint, then per step
//   batch = loader.next(); out = model(batch); loss.backward(); [after_backward: gradient all-reduce];
//   clip to optim.grad_clip; lr = cosine(step); optimizer.step(); model.after_step(out)  (EMA + enqueue)
// logging one JSONL line per step (losses, lr, grad norm, ms for data/forward/backward/step, voxels, segments),
// checkpointing every run.checkpoint_every steps and at the end, and finally exporting the query backbone as
// RUN_DIR/backbone.pt (checkpoint.hpp format, read by psa-finetune). Only rank 0 writes files and shows progress.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>

#include "psa/trainer/collectives.hpp"
#include "psa/trainer/data/pretrain_dataset.hpp"
#include "psa/trainer/ssl/pretrain_model.hpp"
#include "psa/trainer/train/pretrain_config.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace psa::trainer::train {

// Call points for a data-parallel runtime; every member may be empty.
struct PretrainHooks {
  // After the model is built (and restored on resume), before the first step: broadcast rank 0's weights, build
  // the gradient reducer over model.trainable_parameters().
  std::function<void(PretrainModelImpl& model)> model_ready;
  std::function<void()> before_backward;  // e.g. GradientAllReducer::prepare_for_backward
  std::function<void()> after_backward;   // e.g. GradientAllReducer::synchronize (gradients all-reduced here)
};

struct PretrainRunOptions {
  bool resume = false;                           // continue from the newest readable checkpoint, if any
  bool quiet = false;                            // no progress bar
  std::int64_t stop_after_steps = 0;             // stop (with a checkpoint) once this many steps are done; 0 = run to the end
  const std::atomic<bool>* stop_requested = nullptr;  // set by a signal handler: checkpoint and return early
};

struct PretrainResult {
  std::int64_t steps = 0;            // steps completed (the whole run, including those before a resume)
  std::int64_t total_steps = 0;      // steps the schedule spans
  std::int64_t resumed_from = -1;    // step restored from a checkpoint, -1 for a fresh start
  bool finished = false;             // all total_steps done and backbone.pt exported
  double last_loss = 0;              // total loss of the last step run in this process
  double steps_per_second = 0;       // of this process's steps
  std::int64_t skipped_frames = 0;   // frames left out or replaced because of bad caches (data.skip_bad)
  std::filesystem::path backbone;    // the exported backbone (empty unless finished)
};

// The torch device named by run.device; psa::UsageError when CUDA is asked for but not available.
c10::Device resolve_device(const std::string& name);

// Runs (or continues) a pretraining run in `run`. Throws psa::Error for unreadable frames (file/frame context), an
// empty dataset, a non-finite loss or gradient (naming the step and frames), and psa::UsageError when resuming a
// run whose stored configuration differs (listing the keys).
PretrainResult run_pretraining(const PretrainConfig& config, const PretrainDataPaths& paths, const RunDirectory& run,
                               const Collectives& collectives, const PretrainRunOptions& options, const PretrainHooks& hooks = {});

}  // namespace psa::trainer::train
