#pragma once
// psa-eval's segmentation task as a library call (docs/finetune.md): a fine-tuned model (psa-finetune's model.pt)
// predicts every point of the chosen frames; the confusion matrix gives mIoU and per-class IoU, written as
// OUT/metrics.json and OUT/confusion.txt (also printed), with SemanticKITTI .label prediction files beside them.
#include <string>
#include <vector>

namespace psa::trainer::seg {

struct SegEvalOptions {
  std::string model;                 // psa-finetune's RUN/model.pt
  std::string dataset;               // labelled dataset
  std::string split = "val";         // val (SemanticKITTI sequence 08) | train (00-07, 09, 10) | all
  std::vector<int> sequences;        // exactly these sequences (overrides split)
  std::string out;                   // output folder
  double voxel_size = 0;             // voxel edge, m; 0 = 0.1, the fine-tuning default
  int max_frames = 0;                // at most this many frames (0 = all)
  bool write_labels = true;          // write OUT/sequences/XX/predictions/NNNNNN.label
  std::string device = "cpu";        // cpu | cuda | cuda:N
  int threads = 0;                   // compute threads (0 = every CPU)
  bool quiet = false;                // no progress output
};

// psa::UsageError for bad options or an empty frame selection; psa::Error naming the file and frame otherwise.
void evaluate_segmentation(const SegEvalOptions& options);

}  // namespace psa::trainer::seg
