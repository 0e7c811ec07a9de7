#pragma once
// One pretraining batch as the data loader hands it to the model: both views of B scenes, voxelised, with the
// clusters common to both views numbered batch-wide as "segments". Plain C++ (no torch) so loader threads can
// build it; the model turns it into sparse tensors on its device.
#include <cstdint>
#include <string>
#include <vector>

#include "psa/trainer/voxelize.hpp"

namespace psa::trainer {

inline constexpr int kBoxValues = 7;  // x, y, z, l, w, h, heading (sensor frame of the augmented view)

struct PretrainView {
  std::vector<Voxelization> scenes;         // one per scene, in batch order (frame b = batch index b)
  // Per voxel of the whole batch (scene order, then row order): the segment of its cluster in
  // [0, PretrainBatch::segment_count), or -1 (ground, noise, a cluster not in both views, no box).
  std::vector<std::int64_t> voxel_segment;
  // kBoxValues per voxel (same order): the box of the voxel's cluster in this view; NaN where voxel_segment < 0.
  std::vector<float> voxel_box;
  // kBoxValues per segment: the segment's box in this view (sc-delta targets).
  std::vector<float> segment_box;
  // Per voxel (same order): the cluster id of the voxel's representative point in this view, or -1; segments are
  // the ids common to both views (for logs and tests; the losses need only voxel_segment).
  std::vector<std::int32_t> voxel_cluster;
  // Per scene: offset of its first voxel in the per-voxel arrays above (scenes + 1 entries, last = total voxels).
  std::vector<std::int64_t> voxel_offset;
};

struct PretrainBatch {
  PretrainView query, key;
  std::int64_t segment_count = 0;            // clusters common to both views, over the whole batch
  std::vector<std::int64_t> segment_scene;   // per segment: its scene's batch index
  std::vector<std::int32_t> segment_cluster; // per segment: the cluster id in its frame's cluster cache
  std::vector<std::int64_t> sample_index;    // per scene: index into the dataset's frame list
  std::vector<std::string> frame_id;         // per scene: frame id, for error messages and logs
  std::int64_t epoch = 0;                    // data position of this batch: epoch ...
  std::int64_t batch_in_epoch = 0;           // ... and batch within it (resume restarts after it)
  double load_ms = 0;                        // wall time spent reading + augmenting + voxelising (all scenes)
  std::int64_t replacements = 0;             // scenes replaced because a view had no cluster point
  std::int64_t skipped_bad = 0;              // frames replaced because they failed to load (skip_bad)

  std::int64_t scenes() const { return static_cast<std::int64_t>(query.scenes.size()); }
};

}  // namespace psa::trainer
