#pragma once
// psa-probe's experiment as a library call (docs/probe.md): features of a frozen backbone (psa-train's backbone.pt,
// the backbone of psa-finetune's model.pt, or a random init of a named variant) once per frame, a linear
// classifier trained on the training frames' voxels, evaluated on every point of the test frames; writes
// OUT/metrics.json and OUT/confusion.txt and prints the confusion table and a timing line.
#include <cstdint>
#include <string>
#include <vector>

#include "psa/trainer/seg/linear_probe.hpp"

namespace psa::trainer::seg {

struct ProbeRunOptions {
  std::string backbone_file;               // checkpoint, model.pt, or "none" for a random-init backbone
  std::string variant = "cpu";             // MinkUNet variant for backbone_file "none"
  std::uint64_t init_seed = 0;             // its initialisation seed
  std::string train_dataset;               // labelled frames the probe is trained on
  std::vector<int> train_sequences;        // only these sequences (empty = all)
  double labels_percent = 100;             // share of the training frames (psa-finetune's interval rule)
  std::string test_dataset;                // labelled frames it is scored on (every point)
  std::vector<int> test_sequences;         // only these sequences (empty = all)
  std::string out;                         // output folder
  std::string norm = "frame";              // batch norm during feature extraction: frame | stored
  std::string learning_map = "auto";       // semantickitti | nuscenes | waymo | auto (from the frame format)
  double voxel_size = 0.1;                 // m, the fine-tuning default
  LinearProbeParams probe;                 // the classifier's training
  std::string device = "cpu";              // cpu | cuda | cuda:N
  int threads = 0;                         // compute threads (0 = every CPU)
  bool quiet = false;                      // no progress bars
};

// psa::UsageError for bad options or empty frame selections (checked before the feature pass), psa::Error naming
// the file for unreadable frames or checkpoints.
void run_linear_probe_experiment(const ProbeRunOptions& options);

}  // namespace psa::trainer::seg
