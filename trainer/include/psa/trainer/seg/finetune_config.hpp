#pragma once
// Every key of psa-finetune's configuration (trainer/configs/finetune*.yaml; docs/finetune.md), bound to the
// parameter structs the fine-tuning library takes.
#include <string>
#include <vector>

#include "psa/common/config.hpp"
#include "psa/trainer/seg/finetune.hpp"
#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_loss.hpp"

namespace psa::trainer::seg {

struct FinetuneConfig {
  std::string model_variant = "reference";  // backbone when --pretrained none (minkunet_variant_names())
  std::string learning_map = "auto";        // semantickitti | nuscenes | waymo | auto (from the frame format)
  std::vector<int> train_sequences = {0, 1, 2, 3, 4, 5, 6, 7, 9, 10};  // SemanticKITTI train (08 is val); [] = all
  std::string voxel_rounding = "nearest";   // coordinate = round(xyz / voxel) as the reference voxeliser
  int split_interval = 0;                   // 0 = from the dataset and --labels-percent (label_interval)
  SegDataParams data;                       // voxels, point cap, augmentation
  SegLossParams loss;                       // CE + Lovász weights
  FinetuneParams train;                     // optimisation

  // Binds every key ("model.variant", "data.voxel_size", "train.lr", ...) to the fields above.
  config::Params params();
};

}  // namespace psa::trainer::seg
