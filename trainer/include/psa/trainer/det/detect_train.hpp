#pragma once
// psa-detect's training and prediction (docs/detection.md): the detector of detection_model.hpp trained on KITTI-
// layout frames with OpenPCDet's adam_onecycle recipe (AdamW, one-cycle learning rate and beta1, gradient clip),
// an optional warm-up with the backbone frozen (its weights and its batch-norm statistics: the backbone runs in eval
// mode), the run-folder, checkpoint, resume and JSONL-log machinery of psa-train; and prediction to label_2 files.
// The data order and every augmentation derive from (seed, step), so a resumed run continues exactly.
#include <c10/core/Device.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "psa/common/config.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/gt_boxes.hpp"
#include "psa/data/kitti_object.hpp"
#include "psa/trainer/collectives.hpp"
#include "psa/trainer/det/detection_model.hpp"
#include "psa/trainer/det/detection_sample.hpp"
#include "psa/trainer/det/gt_sampling.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace psa::trainer::det {

struct DetectTrainParams {
  int epochs = 80;                  // passes over the training frames (OpenPCDet's KITTI schedules: 80)
  int batch_size = 4;               // frames per step
  std::int64_t max_steps = 0;       // stop after this many steps; 0 = epochs x steps per epoch
  std::int64_t warmup_steps = 0;    // first steps with the backbone frozen (weights and BN statistics); 0 = none
  double lr = 0.006;                // one-cycle peak learning rate (the reference Part-A2-free recipe)
  double weight_decay = 0.01;       // decoupled (AdamW)
  double div_factor = 10;           // the cycle starts at lr / div_factor and ends at lr / div_factor / 1e4
  double pct_start = 0.4;           // share of the steps spent rising to the peak
  double beta1_high = 0.95, beta1_low = 0.85;  // Adam beta1 cycles high -> low -> high against the learning rate
  double beta2 = 0.99;              // Adam beta2 (OpenPCDet's adam_onecycle)
  double grad_clip = 10;            // max gradient L2 norm; <= 0 disables
  double regression_weight = 0.25;  // weight of the L1 regression loss against the heat-map loss (CenterPoint)
  std::uint64_t seed = 0;           // data order, augmentation and head initialisation
  std::int64_t checkpoint_every = 0;  // steps between checkpoints; 0 = every epoch end
  int keep_checkpoints = 2;         // step checkpoints kept besides last.ckpt
  int log_every = 1;                // steps between log.jsonl lines (the last step is always logged)

  void validate() const;  // psa::UsageError naming the field
};

// OpenPCDet's one-cycle: cosine from lr/div to lr over pct_start of the steps, then cosine down to lr/div/1e4;
// beta1 moves the other way (high -> low -> high).
double one_cycle_lr(const DetectTrainParams& p, std::int64_t step, std::int64_t total);
double one_cycle_beta1(const DetectTrainParams& p, std::int64_t step, std::int64_t total);

struct DetectPredictParams {
  int top_k = 100;           // peaks decoded per frame
  double min_score = 0.1;    // lower-scoring peaks are dropped
  double nms_iou = 0.1;      // per-class BEV NMS threshold (objects of one class do not overlap on the ground)
  double image_width = 1242, image_height = 375;  // px: the label_2 2-D boxes are clipped to this image
};

// Every key of psa-detect's configuration (--config / --set), with the objects it fills.
struct DetectConfig {
  std::string backbone = "cpu";      // MinkUNet variant when training without --pretrained
  DetectionModelConfig model;
  DetectionSampleParams sample;
  DetectionAugmentParams augment;
  bool augment_enabled = true;       // train-time flip / rotation / scaling and GT-box sampling
  GtSamplingParams gt_sampling;      // per_class filled from the three counts below by resolve()
  int gt_sampling_car = 15, gt_sampling_pedestrian = 10, gt_sampling_cyclist = 10;  // pasted per sample at most (OpenPCDet's KITTI groups)
  DetectTrainParams train;
  DetectPredictParams predict;

  config::Params params();           // binds every key
  // After the keys are applied: the sample parameters take the model's grid and classes, then every part is
  // validated (psa::UsageError naming the key).
  void resolve();
};

// A training or prediction frame: the scan and its KITTI label and calib (label empty for an unlabelled split).
struct DetectionFrame {
  data::FrameRef ref;
  std::filesystem::path label, calib;
};

// The frames of a KITTI-layout split folder (velodyne/ with label_2/ and calib/ beside it), optionally only those
// of an ImageSets file. `need_labels`: a frame without a label_2 file is an error naming it.
std::vector<DetectionFrame> discover_detection_frames(const std::filesystem::path& split, const std::filesystem::path& image_set,
                                                      bool need_labels);

struct DetectTrainResult {
  std::int64_t steps = 0;
  std::int64_t resumed_from = -1;
  double last_loss = 0;
};

// DataParallel's call points (distributed/data_parallel.hpp); a single process leaves them empty.
struct DetectHooks {
  std::function<void(DetectionModelImpl&)> model_ready;  // after building and restoring, before the first step
  std::function<void()> before_backward;
  std::function<void()> after_backward;                  // gradients are summed over ranks when it returns
};

// Trains `model` (already on `device`) in `run`; resumes from the newest readable checkpoint when `resume` is set;
// exports RUN/model.pt at the end. Throws psa::Error naming the frame for unreadable input or a non-finite loss.
// With several ranks a step's global batch is world_size x batch_size frames of the epoch order and rank r trains
// its r-th block, each frame augmented by its slot in the global batch; the losses are divided by counts over all
// ranks, so `hooks` must sum the gradients (GradientReduction::sum). The backbone's batch norm is synchronised by
// DataParallel; the 2-D trunk's uses each rank's own BEV maps (as DDP without SyncBatchNorm), so results equal one
// process with the whole batch exactly only with model.bev_layers 0.
DetectTrainResult run_detection_training(DetectionModelImpl& model, const train::RunDirectory& run, const std::vector<DetectionFrame>& frames,
                                         const DetectConfig& config, std::uint64_t config_hash, const c10::Device& device, bool resume,
                                         bool quiet, const Collectives& collectives = Collectives(), const DetectHooks& hooks = {});

// Freezes (or unfreezes) the backbone: no gradients, and eval mode so its batch-norm statistics stay as they are.
void set_backbone_frozen(DetectionModelImpl& model, bool frozen);

// The label_2 objects the model finds in one sample: decoded peaks, per-class BEV NMS, boxes placed in the camera
// frame by `calib`, with their clipped image boxes (detections outside the image are left out) and scores.
std::vector<data::KittiObject> predict_objects(DetectionModelImpl& model, const DetectionSample& sample, const data::KittiCalib& calib,
                                               const DetectPredictParams& params, const c10::Device& device);

}  // namespace psa::trainer::det
