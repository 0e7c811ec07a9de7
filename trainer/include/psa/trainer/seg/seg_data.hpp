#pragma once
// Labelled frames as segmentation samples: training ids per point, the PSA-SSL fine-tuning input (0.1 m voxels, at most
// 80000 sampled points) and train-time augmentation (world flip x/y, rotation about z, scaling). Plain C++
// (no torch), so loader threads can build samples; the loss runs on voxels (each voxel takes the label of the
// point whose features it carries) and evaluation carries voxel predictions back to every point.
#include <cstdint>
#include <string>
#include <vector>

#include "psa/data/frame.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/voxelize.hpp"

namespace psa::trainer::seg {

struct SegAugmentParams {
  bool enabled = true;              // train-time augmentation on/off (evaluation never augments)
  double flip_x_probability = 0.5;  // y -> -y with this probability (reference: p 0.5)
  double flip_y_probability = 0.5;  // x -> -x with this probability (reference: p 0.5)
  double max_rotation_deg = 45;     // rotation about z by U(-max, max) degrees (reference: ±45°)
  double scale_min = 0.95;          // uniform scaling factor U(min, max) (reference: 0.95 to 1.05)
  double scale_max = 1.05;          // reference: 1.05
};

struct SegDataParams {
  VoxelizeParams voxel{0.1, VoxelRounding::nearest, VoxelReduction::first_point, 0, 0};  // 0.1 m, round, as the reference
  std::int64_t max_points = 80000;  // training samples keep at most this many points, drawn at random, as the reference; 0 = all
  SegAugmentParams augment;         // training only
};

struct SegSample {
  std::string frame_id;                     // for errors and prediction file names
  Voxelization voxels;                      // the network input; point_to_voxel covers `point_label`'s points
  std::vector<std::int64_t> voxel_label;    // per voxel: training id of its representative point
  std::vector<std::uint16_t> point_label;   // per point of the sample: training id (evaluation: every file point)
  std::vector<std::uint32_t> source_point;  // per point of the sample: its index in the file
};

// Training ids of the frame's labels. Throws psa::Error (file/frame context) when the frame has no labels or
// their count differs from the cloud's.
std::vector<std::uint16_t> training_labels(const data::Frame& frame, const data::LearningMap& map);

// Finite points only; at most max_points of them drawn without replacement from `seed` (kept in file order);
// augmented from `seed`; voxelised. Throws psa::Error when no finite point remains.
SegSample make_training_sample(const data::Frame& frame, const data::LearningMap& map, const SegDataParams& params,
                               std::uint64_t seed);

// Every point of the file in order, not augmented, not sampled; NaN/Inf points get point_to_voxel -1.
SegSample make_eval_sample(const data::Frame& frame, const data::LearningMap& map, const SegDataParams& params);

// Raw id written for each training id in prediction files: the raw id named like the class (SemanticKITTI 5 ->
// 20 other-vehicle, as semantic-kitti-api's learning_map_inv), else the smallest raw id mapping to it, else 0.
std::vector<std::uint32_t> inverse_learning_map(const data::LearningMap& map);

}  // namespace psa::trainer::seg
