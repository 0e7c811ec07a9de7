#include "psa/trainer/det/detection_sample.hpp"

#include <algorithm>
#include <cmath>

#include "psa/augment/scene.hpp"
#include "psa/augment/view_ops.hpp"
#include "psa/common/error.hpp"

namespace psa::trainer::det {

DetectionSample make_detection_sample(const PointCloud& cloud, const std::vector<data::GtBox>& gt, const DetectionSampleParams& params,
                                      const DetectionAugmentParams& augment_params, augment::Rng* rng) {
  params.grid.validate();
  // The augmentations act on an augment::Scene: the points plus one box per target (no point belongs to a box
  // cluster: world transforms move points and boxes alike and need no membership).
  augment::Scene scene;
  // Non-finite points are dropped here (voxelisation would drop them too, but the augmentations refuse them).
  for (std::size_t i = 0; i < cloud.size(); ++i)
    if (std::isfinite(cloud.x[i]) && std::isfinite(cloud.y[i]) && std::isfinite(cloud.z[i]) && std::isfinite(cloud.intensity[i]))
      scene.cloud.push_back(cloud.x[i], cloud.y[i], cloud.z[i], cloud.intensity[i]);
  scene.cluster.assign(scene.cloud.size(), augment::kNoCluster);
  std::vector<int> cls;
  for (std::size_t k = 0; k < gt.size(); ++k) {
    const auto it = std::find(params.classes.begin(), params.classes.end(), gt[k].name);
    if (it == params.classes.end()) continue;
    const Box3D& b = gt[k].box;
    if (!std::isfinite(b.cx + b.cy + b.cz + b.l + b.w + b.h + b.yaw)) throw Error("GT box " + std::to_string(k) + " (" + gt[k].name + ") has a non-finite value");
    scene.boxes.push_back({static_cast<std::int32_t>(scene.boxes.size()), b});
    cls.push_back(static_cast<int>(it - params.classes.begin()));
  }
  if (rng && !scene.empty()) {
    augment::world_flip(scene, augment_params.flip_probability, 0.0, *rng);
    augment::world_rotation(scene, augment_params.max_rotation_rad, *rng);
    augment::world_scaling(scene, augment_params.scale_low, augment_params.scale_high, *rng);
    augment::wrap_headings(scene);
  }
  // Points in the detection range only: far points cost voxels and never reach the BEV map.
  DetectionSample s;
  PointCloud& in_range = s.points;
  const PointCloud& c = scene.cloud;
  const BevGrid& g = params.grid;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c.x[i] >= g.x_min && c.x[i] < g.x_max && c.y[i] >= g.y_min && c.y[i] < g.y_max && c.z[i] >= params.z_min && c.z[i] < params.z_max)
      in_range.push_back(c.x[i], c.y[i], c.z[i], c.intensity[i]);
  s.voxels = voxelize(in_range, params.voxel);
  for (std::size_t k = 0; k < scene.boxes.size(); ++k) s.objects.push_back({scene.boxes[k].box, cls[k]});
  s.targets = make_center_targets(s.objects, static_cast<int>(params.classes.size()), params.grid, params.targets);
  return s;
}

}  // namespace psa::trainer::det
