#pragma once
// One training or evaluation sample of the detector: a frame's points and GT boxes, augmented together (the
// boxes move, turn and scale exactly with the points), cut to the detection range, voxelised, with the
// CenterPoint targets of its boxes. Plain C++ plus the tensors of the targets, so a data loader can run it.
#include <string>
#include <vector>

#include "psa/augment/random.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/trainer/det/center_head.hpp"
#include "psa/trainer/voxelize.hpp"

namespace psa::trainer::det {

struct DetectionAugmentParams {
  double flip_probability = 0.5;        // mirror y -> -y (OpenPCDet's random_world_flip along x)
  double max_rotation_rad = 0.78539816;  // global rotation about z by U(-max, max): pi/4 (OpenPCDet's KITTI configs)
  double scale_low = 0.95, scale_high = 1.05;  // global scaling by U(low, high) (OpenPCDet's KITTI configs)
};

struct DetectionSampleParams {
  std::vector<std::string> classes = {"Car", "Pedestrian", "Cyclist"};  // GT names that are targets; others are background
  BevGrid grid;                     // x/y detection range and BEV cell
  double z_min = -3.0, z_max = 1.0;  // m: points outside are dropped (OpenPCDet's KITTI range)
  VoxelizeParams voxel;             // the backbone's voxels (0.1 m, as pretrained)
  CenterTargetParams targets;       // Gaussian radius rules
};

struct DetectionSample {
  PointCloud points;             // the augmented points in range (x, y, z, intensity)
  Voxelization voxels;           // of `points`
  std::vector<GtObject> objects;  // the boxes after augmentation, class-mapped; those outside the grid included
  CenterTargets targets;         // on the CPU
};

// `rng` null: no augmentation (evaluation). Throws psa::Error for a GT box with a non-finite value.
DetectionSample make_detection_sample(const PointCloud& cloud, const std::vector<data::GtBox>& gt, const DetectionSampleParams& params,
                                      const DetectionAugmentParams& augment, augment::Rng* rng);

}  // namespace psa::trainer::det
