#include "psa/trainer/seg/seg_data.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "psa/augment/random.hpp"
#include "psa/augment/scene.hpp"
#include "psa/augment/view_ops.hpp"
#include "psa/common/error.hpp"

namespace psa::trainer::seg {

namespace {

ErrorContext frame_context(const data::Frame& frame) { return {"", frame.id}; }

// Per-voxel labels from the representative point of each voxel (indices into `point_label`).
std::vector<std::int64_t> voxel_labels(const Voxelization& v, const std::vector<std::uint16_t>& point_label) {
  std::vector<std::int64_t> out(v.representative.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = point_label[static_cast<std::size_t>(v.representative[i])];
  return out;
}

void check_params(const SegDataParams& p) {
  if (p.max_points < 0) throw UsageError("max_points must be >= 0, got " + std::to_string(p.max_points));
  const SegAugmentParams& a = p.augment;
  if (!(a.flip_x_probability >= 0 && a.flip_x_probability <= 1 && a.flip_y_probability >= 0 && a.flip_y_probability <= 1))
    throw UsageError("flip probabilities must lie in [0, 1], got " + std::to_string(a.flip_x_probability) + " and " +
                     std::to_string(a.flip_y_probability));
  if (!(a.max_rotation_deg >= 0 && a.max_rotation_deg <= 180))
    throw UsageError("max_rotation_deg must lie in [0, 180], got " + std::to_string(a.max_rotation_deg));
  if (!(a.scale_min > 0 && a.scale_min <= a.scale_max && std::isfinite(a.scale_max)))
    throw UsageError("scaling range must satisfy 0 < scale_min <= scale_max, got [" + std::to_string(a.scale_min) + ", " +
                     std::to_string(a.scale_max) + "]");
}

}  // namespace

std::vector<std::uint16_t> training_labels(const data::Frame& frame, const data::LearningMap& map) {
  if (!frame.has_labels()) throw Error("frame has no label file; fine-tuning and evaluation need labels", frame_context(frame));
  check_per_point_size(frame.labels->size(), frame.cloud.size(), "labels");
  return map.map_all(frame.labels->semantic);
}

SegSample make_training_sample(const data::Frame& frame, const data::LearningMap& map, const SegDataParams& params,
                               std::uint64_t seed) {
  check_params(params);
  const std::vector<std::uint16_t> all_labels = training_labels(frame, map);
  std::vector<std::uint32_t> keep;
  keep.reserve(frame.cloud.size());
  for (std::size_t i = 0; i < frame.cloud.size(); ++i)
    if (frame.cloud.is_finite(i)) keep.push_back(static_cast<std::uint32_t>(i));
  if (keep.empty()) throw Error("frame has no finite point to train on", frame_context(frame));
  augment::Rng rng(seed);
  if (params.max_points > 0 && keep.size() > static_cast<std::size_t>(params.max_points)) {
    // Partial Fisher-Yates: the first max_points entries become a uniform sample without replacement.
    const std::size_t m = static_cast<std::size_t>(params.max_points);
    for (std::size_t i = 0; i < m; ++i) std::swap(keep[i], keep[i + rng.below(keep.size() - i)]);
    keep.resize(m);
    std::sort(keep.begin(), keep.end());  // file order, so first-point voxel reduction stays deterministic
  }

  augment::Scene scene;
  scene.context = frame_context(frame);
  scene.cloud.reserve(keep.size());
  for (std::uint32_t i : keep) scene.cloud.push_back(frame.cloud.x[i], frame.cloud.y[i], frame.cloud.z[i], frame.cloud.intensity[i]);
  scene.cluster.assign(keep.size(), augment::kNoCluster);
  const SegAugmentParams& a = params.augment;
  if (a.enabled) {
    augment::world_flip(scene, a.flip_x_probability, a.flip_y_probability, rng);
    augment::world_rotation(scene, a.max_rotation_deg * std::numbers::pi / 180.0, rng);
    augment::world_scaling(scene, a.scale_min, a.scale_max, rng);
  }

  SegSample sample;
  sample.frame_id = frame.id;
  sample.source_point = std::move(keep);
  sample.point_label.resize(sample.source_point.size());
  for (std::size_t i = 0; i < sample.source_point.size(); ++i) sample.point_label[i] = all_labels[sample.source_point[i]];
  VoxelizeParams voxel = params.voxel;
  voxel.seed = augment::mix_seed(seed, 1);
  sample.voxels = voxelize(scene.cloud, voxel);
  sample.voxel_label = voxel_labels(sample.voxels, sample.point_label);
  return sample;
}

SegSample make_eval_sample(const data::Frame& frame, const data::LearningMap& map, const SegDataParams& params) {
  check_params(params);
  SegSample sample;
  sample.frame_id = frame.id;
  sample.point_label = training_labels(frame, map);
  sample.source_point.resize(frame.cloud.size());
  for (std::size_t i = 0; i < sample.source_point.size(); ++i) sample.source_point[i] = static_cast<std::uint32_t>(i);
  VoxelizeParams voxel = params.voxel;
  voxel.max_voxels = 0;  // every point must get a prediction
  try {
    sample.voxels = voxelize(frame.cloud, voxel);
  } catch (const Error& e) {
    throw e.with_context(frame_context(frame));
  }
  sample.voxel_label = voxel_labels(sample.voxels, sample.point_label);
  return sample;
}

std::vector<std::uint32_t> inverse_learning_map(const data::LearningMap& map) {
  std::vector<std::uint32_t> inverse(static_cast<std::size_t>(map.num_classes()), 0);
  std::vector<bool> named(inverse.size(), false), found(inverse.size(), false);
  for (std::uint16_t raw : map.raw_ids()) {  // ascending, so the first hit is the smallest raw id
    const std::uint16_t train = map.map(raw);
    const bool same_name = map.raw_name(raw) == map.class_name(train);
    if (named[train]) continue;
    if (!found[train] || same_name) {
      inverse[train] = raw;
      found[train] = true;
      named[train] = same_name;
    }
  }
  return inverse;
}

}  // namespace psa::trainer::seg
