#pragma once
// The resolved configuration of a psa-train run: method preset, backbone variant, ablation switches, model,
// data, optimisation and run fields, bound to dotted YAML keys (docs/training.md lists them all):
//   method: psa-sc            sc | dc | psa-sc | psa-dc | sc-delta  (PretrainModelConfig presets)
//   backbone: reference       reference | minkunet14 | tiny         (MinkUNetConfig variants)
//   lpa: single               off | single | mixed: beam-pattern augmentation (alias of data.lidar_aug)
//   box_reg: on               on | off: the PSA box-regression head (alias of model.box_regression)
//   model.*, data.*, beam.*, optim.*, run.*
// Resolution order: the method preset (model fields, and lpa: single for psa-*, off for the baselines), then the
// backbone variant, then every other key of the files and --set. A key that does not exist is a psa::UsageError
// listing the valid keys.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "psa/common/config.hpp"
#include "psa/trainer/data/pretrain_data_params.hpp"
#include "psa/trainer/ssl/pretrain_model_config.hpp"
#include "psa/trainer/train/lr_schedule.hpp"
#include "psa/trainer/train/sgd.hpp"

namespace psa::trainer::train {

struct PretrainOptimization {
  SgdParams sgd;                        // lr 0.12, momentum 0.9, Nesterov, wd 1e-4 (the reference pretraining configs)
  double eta_min_ratio = 1e-3;          // cosine floor = lr / 1000 (reference)
  std::string schedule = "per_iteration";  // per_iteration (default) | per_epoch (the reference script: once per epoch)
  std::int64_t warmup_steps = 0;        // linear warm-up steps (reference: none)
  double grad_clip = 10;                // max gradient L2 norm (reference: 10); <= 0 disables clipping
  int epochs = 200;                     // passes over the dataset (the paper: 200 main runs, 30 sensitivity)
  std::int64_t batch_size = 8;          // scenes per step on each rank (reference configs: 8-16 per GPU)
  std::int64_t max_steps = 0;           // total optimiser steps; 0 = epochs x iters_per_epoch. The cosine spans it.

  void validate() const;  // psa::UsageError naming the key
};

struct PretrainRunParams {
  std::uint64_t seed = 0;               // torch generator seed: weight init, dropout (data.seed drives the data)
  std::int64_t checkpoint_every = 500;  // steps between checkpoints (a final one is always written); 0 = only the last
  int keep_checkpoints = 3;             // step checkpoints kept besides last.ckpt; <= 0 keeps all
  int log_every = 1;                    // steps between log.jsonl lines (the last step is always logged)
  int workers = 2;                      // data-loader threads; 0 = load on the training thread
  int prefetch_batches = 2;             // batches loaded ahead
  std::string device = "cpu";           // cpu | cuda | cuda:N
  int threads = 0;                      // torch intra-op threads; 0 = every CPU this process may use
  std::string init_from;                // psa-train checkpoint (or run folder: its newest) whose model state (both
                                        // encoders, heads, queue) starts a fresh run; "" = random init

  void validate() const;  // psa::UsageError naming the key
};

struct PretrainConfig {
  std::string method = "psa-sc";        // preset of model (and lpa); see the file comment
  std::string backbone = "reference";   // reference (21.7 M) | minkunet14 | tiny
  std::string lpa = "single";           // beam-pattern augmentation switch; mirrored into data.lidar_aug
  std::string box_reg = "on";           // box-regression switch; mirrored into model.box_regression
  PretrainModelConfig model = PretrainModelConfig::psa_sc();
  PretrainDataParams data;
  PretrainOptimization optim;
  PretrainRunParams run;

  // Every key with its current value and help (for --help-params and config.yaml).
  std::string describe() const;
  // The whole configuration as YAML (written to RUN_DIR/config.yaml; reading it back gives the same config).
  std::string to_yaml() const;
  // Hash of every key that changes the training trajectory (all but the run.* bookkeeping keys except run.seed):
  // a resume under a different hash is refused.
  std::uint64_t trajectory_hash() const;
  void validate() const;
};

// "psa-sc" or "psa_sc" -> the PretrainModelConfig preset name ("psa_sc"); psa::UsageError listing the methods.
std::string canonical_method(const std::string& name);
std::vector<std::string> method_names();  // sc, dc, psa-sc, psa-dc, sc-delta
// reference | minkunet14 | tiny -> the MinkUNet configuration with 4 input channels; psa::UsageError otherwise.
MinkUNetConfig backbone_variant(const std::string& name);

// Resolves `tree` (YAML files + --set) as the file comment describes and validates the result.
PretrainConfig resolve_pretrain_config(const config::Tree& tree);

// The keys of `a` and `b` (two config.yaml texts) whose values differ, as "key: old -> new" lines.
std::vector<std::string> config_differences(const std::string& a_yaml, const std::string& b_yaml);

}  // namespace psa::trainer::train
