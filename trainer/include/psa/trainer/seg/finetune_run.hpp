#pragma once
// psa-finetune's job as a library call (docs/finetune.md): the configuration resolved from the YAML tree, the
// label split chosen before anything is written, MinkUNet (from a checkpoint or fresh) plus a linear head, the run
// folder (config.yaml guarding --resume, label_split.txt) and the training loop, data-parallel when asked.
#include <string>

#include "psa/common/config.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"

namespace psa::trainer::seg {

struct FinetuneRunOptions {
  std::string dataset;                 // labelled dataset (SemanticKITTI layout, nuScenes, Waymo)
  std::string pretrained;              // MinkUNet checkpoint, or "none" for a backbone from scratch
  std::string out;                     // run folder
  double labels_percent = 1.0;         // share of labelled frames, (0, 100]
  bool resume = false;                 // continue the run in `out` from its newest checkpoint
  bool print_config = false;           // print the resolved configuration (YAML) to stdout and do nothing else
  std::string device = "cpu";          // cpu | cuda | cuda:N
  int threads = 0;                     // compute threads (0 = every CPU)
  bool quiet = false;                  // no progress output
  config::Tree config;                 // --config files and --set overrides
  DistributedOptions distributed;      // data parallelism (docs/distributed.md)
};

// psa::UsageError for bad options, an empty frame selection or a --resume with another configuration (before the
// run folder is touched where possible); psa::Error naming the file for unreadable frames or checkpoints.
void run_finetune_job(const FinetuneRunOptions& options);

}  // namespace psa::trainer::seg
