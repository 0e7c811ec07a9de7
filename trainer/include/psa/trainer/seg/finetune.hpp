#pragma once
// The PSA-SSL segmentation fine-tuning loop on the run-directory, checkpoint and log machinery of psa-train
// (train/*.hpp): SGD (Nesterov, lr 0.24, wd 1e-4) with the per-iteration cosine (floor 1e-5), gradient clip 10,
// CE + Lovász on voxels of a batch of augmented labelled frames. The data order and every augmentation derive
// from (seed, step), so a resumed run continues exactly where the checkpoint left off.
#include <c10/core/Device.h>

#include <cstdint>
#include <functional>
#include <vector>

#include "psa/data/frame.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/collectives.hpp"
#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_loss.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/train/run_directory.hpp"
#include "psa/trainer/train/sgd.hpp"

namespace psa::trainer::seg {

struct FinetuneParams {
  int epochs = 100;                                 // passes over the labelled split (the paper: 100 for 1 %, 50 for 5 %)
  int batch_size = 16;                              // frames per step (reference: 8 per GPU x 2)
  std::int64_t max_steps = 0;                       // stop after this many steps; 0 = epochs x steps per epoch
  train::SgdParams sgd{0.24, 0.9, true, 1e-4};      // lr, momentum, Nesterov, wd of the reference fine-tuning
  double eta_min_ratio = 1e-5;                      // cosine floor: (1 - 1e-5) * cos-term + 1e-5 (reference, per iteration)
  double grad_clip = 10;                            // max gradient L2 norm (reference: 10); <= 0 disables
  std::uint64_t seed = 0;                           // data order, point sampling and augmentation
  std::int64_t checkpoint_every = 0;                // steps between checkpoints; 0 = at the end of every epoch
  int keep_checkpoints = 2;                         // step checkpoints kept besides last.ckpt
  int log_every = 1;                                // steps between log.jsonl lines (the last step is always logged)

  // Throws psa::UsageError naming the field.
  void validate() const;
};

struct FinetuneInputs {
  std::vector<data::FrameRef> frames;       // the labelled split, in a fixed order
  const data::LearningMap* map = nullptr;   // raw -> training ids
  SegDataParams data;                       // voxels, point cap, augmentation
  SegLossParams loss;                       // CE + Lovász weights, ignore id
  FinetuneParams train;                     // optimisation
  std::uint64_t config_hash = 0;            // hash of the resolved configuration; a resume under another is refused
  bool quiet = false;                       // no progress output
};

struct FinetuneResult {
  std::int64_t steps = 0;          // optimiser steps of the whole run
  std::int64_t resumed_from = -1;  // step restored from a checkpoint, -1 for a fresh start
  double last_loss = 0;            // total loss of the last step run in this process (0 if none ran)
};

// Steps per epoch for `frames` labelled frames (the last batch may be smaller). With data parallelism pass the
// global batch (batch size x world size).
std::int64_t steps_per_epoch(std::size_t frames, int batch_size);

// Data-parallel call points, as psa-train's PretrainHooks (distributed/data_parallel.hpp maps onto them); empty
// functions are skipped.
struct FinetuneHooks {
  std::function<void(SegModelImpl&)> model_ready;  // after building and restoring, before the first step
  std::function<void()> before_backward;
  std::function<void()> after_backward;            // gradients are reduced over ranks when it returns
};

// Trains `model` (already on `device`) in `run`: resumes from its newest readable checkpoint when `resume` is
// set and one exists, logs to log.jsonl, checkpoints, and finally exports model.pt (save_seg_model). Throws
// psa::Error for unreadable frames (file/frame context), a non-finite loss (naming the step), or a checkpoint
// written under another configuration (psa::UsageError). With several ranks, a step's global batch is
// world_size x batch_size frames of the epoch order and rank r trains on its r-th block (so the frames and their
// augmentations equal those of one process with the global batch); only rank 0 logs, checkpoints and exports.
FinetuneResult run_finetune(SegModelImpl& model, const train::RunDirectory& run, const FinetuneInputs& inputs,
                            const c10::Device& device, bool resume, const Collectives& collectives = local_collectives(),
                            const FinetuneHooks& hooks = {});

}  // namespace psa::trainer::seg
