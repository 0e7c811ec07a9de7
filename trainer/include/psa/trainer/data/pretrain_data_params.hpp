#pragma once
// Parameters of the pretraining data pipeline (docs/training.md (section "Data loader")): which frames, how the two views are drawn,
// how they are voxelised, and what to do with frames whose caches are missing or stale. Defaults follow the
// reference loader (prepare_data_pretrain) unless a field's comment says otherwise.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "psa/augment/two_view.hpp"
#include "psa/common/config.hpp"
#include "psa/trainer/voxelize.hpp"

namespace psa::trainer {

struct PretrainDataParams {
  double voxel_size = 0.1;             // voxel edge, metres (reference point_set_to_coord_feats: 0.1)
  std::int64_t max_voxels = 20000;     // per view; more voxels are subsampled without replacement (reference)
  std::string voxel_rounding = "nearest";  // nearest = reference round(xyz / size); floor = MinkowskiEngine quantize
  std::string voxel_reduction = "random";  // random = the reference's shuffle + one point per voxel; first | mean
  bool subtract_min_coordinate = true;     // shift each view's voxel coordinates so every axis starts at 0 (reference)
  int min_box_points = 20;             // mask_boxes_with_few_points: a box with <= this many points after augmentation
                                       // is dropped and its points get no cluster (reference: 20)
  bool use_rejected_clusters = false;  // also keep clusters whose box record is rejected (reference keeps accepted only)
  int max_retries = 10;                // replacement samples drawn when a view has no cluster point (or, with
                                       // skip_bad, the frame is bad) before the load fails (reference: unbounded)
  bool skip_bad = false;               // frames with a missing/corrupt/stale cache are skipped and counted instead of
                                       // failing the run
  bool check_freshness = true;         // verify on load that both caches belong to the frame file (hashes the frame)
  std::uint64_t seed = 0;              // base seed of the epoch order and of every view draw
  std::string pipeline_yaml;           // view pipeline YAML file; empty = augment::ViewPipeline::reference()
  std::string lidar_aug = "single";    // beam-pattern augmentation: off | single | mixed (paper's final configs: single);
                                       // overrides two_view.beam_augmentation and two_view.beam.mode
  std::string format = "auto";         // frame format for discovery and reading (data::parse_frame_format names)
  augment::TwoViewParams two_view;     // the rest of the two-view sampler; keys beam.* bind two_view.beam

  // Keys under "data." (this struct) and "beam." (two_view.beam), for config::Params::apply_sections. The bindings
  // point into this object: apply them while it is alive.
  std::vector<std::pair<std::string, config::Params>> bind();
  // Throws psa::UsageError naming the field and value: non-positive voxel size, negative caps or counts, unknown
  // choice, invalid beam parameters.
  void validate() const;
  // two_view with the lidar_aug switch applied.
  augment::TwoViewParams resolved_two_view() const;
  // The voxeliser settings of one view (its seed is drawn per view by the dataset).
  VoxelizeParams voxelize_params() const;
};

// Applies an "off|single|mixed" switch to `params` (off disables the beam augmentation, the others set its mode);
// throws psa::UsageError for any other name.
void apply_lidar_aug_switch(augment::TwoViewParams& params, const std::string& lidar_aug);

}  // namespace psa::trainer
