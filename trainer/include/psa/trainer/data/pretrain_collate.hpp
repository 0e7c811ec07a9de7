#pragma once
// Collate of the pretraining loader (reference sparse_moco_collator): per scene, the clusters present
// in the voxels of both views (after voxelisation and the voxel cap, so a cluster whose voxels were all capped out
// is not present) become batch-wide segments, numbered in scene order, then by ascending cluster id.
#include <vector>

#include "psa/trainer/data/pretrain_batch.hpp"
#include "psa/trainer/data/pretrain_dataset.hpp"

namespace psa::trainer {

// Moves the samples' voxelisations into the batch and fills the segment tables. epoch / batch_in_epoch stay 0
// (the loader sets them). Throws psa::Error (naming the frame) if a sample's per-voxel arrays disagree in size.
PretrainBatch collate(std::vector<PretrainSample>&& samples);

}  // namespace psa::trainer
