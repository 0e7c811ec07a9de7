#include "psa/trainer/data/pretrain_data_params.hpp"

#include <cmath>

#include "psa/common/error.hpp"
#include "psa/data/frame_format.hpp"

namespace psa::trainer {

std::vector<std::pair<std::string, config::Params>> PretrainDataParams::bind() {
  config::Params p;
  p.add("voxel_size", &voxel_size, "voxel edge, metres");
  p.add("max_voxels", &max_voxels, "voxels kept per view (seeded subsample); 0 = no cap");
  p.add_choice("voxel_rounding", &voxel_rounding, {"nearest", "floor"}, "xyz / voxel_size to integer");
  p.add_choice("voxel_reduction", &voxel_reduction, {"random", "first", "mean"}, "features of a voxel");
  p.add("subtract_min_coordinate", &subtract_min_coordinate, "shift voxel coordinates to start at 0 per axis");
  p.add("min_box_points", &min_box_points, "boxes with <= this many points after augmentation are dropped");
  p.add("use_rejected_clusters", &use_rejected_clusters, "keep clusters whose box was rejected");
  p.add("max_retries", &max_retries, "replacement samples before a load fails");
  p.add("skip_bad", &skip_bad, "skip frames with missing/corrupt/stale caches instead of failing");
  p.add("check_freshness", &check_freshness, "verify on load that the caches belong to the frame file");
  p.add("seed", &seed, "base seed of the epoch order and the view draws");
  p.add("pipeline", &pipeline_yaml, "view pipeline YAML file; empty = the reference pipeline");
  p.add_choice("lidar_aug", &lidar_aug, {"off", "single", "mixed"}, "beam-pattern augmentation of one view");
  p.add("format", &format, "frame format: " + psa::data::frame_format_choices());
  p.add("mask_uncommon_clusters", &two_view.mask_uncommon_clusters,
        "clusters not in both views lose their id before the few-point masking");
  two_view.small_objects.bind(p, "small_object_sampling.");
  std::vector<std::pair<std::string, config::Params>> sections;
  sections.emplace_back("data.", std::move(p));
  sections.emplace_back("beam.", two_view.beam.bind());
  return sections;
}

void apply_lidar_aug_switch(augment::TwoViewParams& params, const std::string& lidar_aug) {
  if (lidar_aug == "off") {
    params.beam_augmentation = false;
  } else if (lidar_aug == "single" || lidar_aug == "mixed") {
    params.beam_augmentation = true;
    params.beam.mode = lidar_aug;
  } else {
    throw UsageError("lidar_aug '" + lidar_aug + "' is not off|single|mixed");
  }
}

augment::TwoViewParams PretrainDataParams::resolved_two_view() const {
  augment::TwoViewParams p = two_view;
  apply_lidar_aug_switch(p, lidar_aug);
  return p;
}

VoxelizeParams PretrainDataParams::voxelize_params() const {
  VoxelizeParams v;
  v.voxel_size = voxel_size;
  v.rounding = parse_voxel_rounding(voxel_rounding);
  v.reduction = parse_voxel_reduction(voxel_reduction);
  v.max_voxels = max_voxels;
  return v;
}

void PretrainDataParams::validate() const {
  if (!(voxel_size > 0) || !std::isfinite(voxel_size))
    throw UsageError("data.voxel_size must be positive and finite, got " + std::to_string(voxel_size));
  if (max_voxels < 0) throw UsageError("data.max_voxels must be >= 0, got " + std::to_string(max_voxels));
  if (min_box_points < 0) throw UsageError("data.min_box_points must be >= 0, got " + std::to_string(min_box_points));
  if (max_retries < 0) throw UsageError("data.max_retries must be >= 0, got " + std::to_string(max_retries));
  parse_voxel_rounding(voxel_rounding);
  parse_voxel_reduction(voxel_reduction);
  psa::data::parse_frame_format(format);
  const auto resolved = resolved_two_view();
  if (resolved.beam_augmentation) resolved.beam.validate();
  two_view.small_objects.validate();
}

}  // namespace psa::trainer
