#pragma once
// psa-detect's two jobs as library calls (docs/detection.md): training a detector on a KITTI-layout split (run
// folder with config.yaml guarding --resume, log.jsonl, checkpoints/, model.pt; data-parallel when asked), and
// writing label_2 predictions (with scores) of a trained model, one file per frame.
#include <string>

#include "psa/common/config.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"

namespace psa::trainer::det {

// What both jobs share.
struct DetectJobOptions {
  std::string dataset;          // KITTI-layout split folder (velodyne/, label_2/, calib/)
  std::string frames_file;      // ImageSets file of the frames to use (empty = every frame)
  std::string out;              // run folder (train) or prediction folder (predict)
  std::string device = "cpu";   // cpu | cuda | cuda:N
  int threads = 0;              // compute threads (0 = every CPU)
  bool quiet = false;           // no progress output
  config::Tree config;          // --config files and --set overrides
};

struct DetectTrainOptions : DetectJobOptions {
  std::string pretrained = "none";  // psa-train backbone.pt (or a torch.save state_dict), or none (random init)
  bool resume = false;              // continue the run in `out` from its newest checkpoint
  bool print_config = false;        // print the resolved configuration to stdout and do nothing else
  DistributedOptions distributed;   // data parallelism (docs/distributed.md)
};

struct DetectPredictOptions : DetectJobOptions {
  std::string model;  // a trained detector (RUN/model.pt)
};

// psa::UsageError for bad options or a --resume with another configuration; psa::Error naming the file otherwise.
void train_detector(const DetectTrainOptions& options);
void predict_detections(const DetectPredictOptions& options);

}  // namespace psa::trainer::det
