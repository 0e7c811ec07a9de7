#pragma once
// Hand-built pretraining batches. A scene is a list of points with cluster ids plus one box per cluster; the
// key view is the query view rotated about z (boxes rotate with it) with jitter, so segments, voxel boxes and
// segment boxes are known exactly. make_synthetic_batch fills scenes with a ground grid and box-shaped clusters.
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "psa/common/point_cloud.hpp"
#include "psa/trainer/data/pretrain_batch.hpp"
#include "psa/trainer/voxelize.hpp"

namespace psa::trainer::test_util {

struct ScenePoint {
  double x, y, z, intensity;
  int cluster;  // index into the scene's boxes, or -1
};
using SceneBox = std::array<double, 7>;  // x, y, z, l, w, h, heading

// Appends one scene (both views) to `batch`; its clusters become segments segment_count .. + boxes.size().
inline void add_scene(PretrainBatch& batch, const std::vector<ScenePoint>& points, const std::vector<SceneBox>& boxes, double key_rotation, std::mt19937_64& rng,
                      const std::string& frame_id) {
  std::normal_distribution<double> jitter(0.0, 0.01);
  const std::int64_t first_segment = batch.segment_count;
  const std::int64_t scene = batch.scenes();
  batch.segment_count += static_cast<std::int64_t>(boxes.size());
  batch.frame_id.push_back(frame_id);
  batch.sample_index.push_back(scene);
  for (std::size_t c = 0; c < boxes.size(); ++c) {
    batch.segment_scene.push_back(scene);
    batch.segment_cluster.push_back(static_cast<std::int32_t>(c));
  }
  for (int view = 0; view < 2; ++view) {
    const double theta = view == 0 ? 0.0 : key_rotation, ct = std::cos(theta), st = std::sin(theta);
    PointCloud cloud;
    for (const ScenePoint& q : points) {
      const double dx = view == 0 ? 0.0 : jitter(rng), dy = view == 0 ? 0.0 : jitter(rng);
      cloud.push_back(static_cast<float>(ct * q.x - st * q.y + dx), static_cast<float>(st * q.x + ct * q.y + dy), static_cast<float>(q.z), static_cast<float>(q.intensity));
    }
    std::vector<std::array<float, 7>> view_boxes;
    for (const SceneBox& b : boxes)
      view_boxes.push_back({static_cast<float>(ct * b[0] - st * b[1]), static_cast<float>(st * b[0] + ct * b[1]), static_cast<float>(b[2]), static_cast<float>(b[3]),
                            static_cast<float>(b[4]), static_cast<float>(b[5]), static_cast<float>(b[6] + theta)});
    PretrainView& target = view == 0 ? batch.query : batch.key;
    target.scenes.push_back(voxelize(cloud, VoxelizeParams{}));
    const Voxelization& vox = target.scenes.back();
    for (std::int64_t r = 0; r < vox.voxels(); ++r) {
      const int cluster = points[static_cast<std::size_t>(vox.representative[static_cast<std::size_t>(r)])].cluster;
      target.voxel_segment.push_back(cluster < 0 ? -1 : first_segment + cluster);
      for (int k = 0; k < kBoxValues; ++k)
        target.voxel_box.push_back(cluster < 0 ? std::numeric_limits<float>::quiet_NaN() : view_boxes[static_cast<std::size_t>(cluster)][static_cast<std::size_t>(k)]);
    }
    for (const auto& b : view_boxes) target.segment_box.insert(target.segment_box.end(), b.begin(), b.end());
  }
}

struct SyntheticBatchParams {
  int scenes = 2;                  // B
  int clusters = 3;                // objects per scene, all common to both views
  int points_per_cluster = 60;     // points sampled inside each object box
  double ground_extent = 3.0;      // ground grid covers [-extent, extent]^2 at z = -1.5
  double ground_step = 0.3;        // ground grid spacing (metres)
  double key_rotation = 0.3;       // radians: the key view is the query view rotated by this about z
  std::uint64_t seed = 1;          // object placement, sizes, intensities and jitter
};

inline PretrainBatch make_synthetic_batch(const SyntheticBatchParams& p = {}) {
  std::mt19937_64 rng(p.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  PretrainBatch batch;
  for (int s = 0; s < p.scenes; ++s) {
    std::vector<ScenePoint> points;
    for (double x = -p.ground_extent; x <= p.ground_extent; x += p.ground_step)
      for (double y = -p.ground_extent; y <= p.ground_extent; y += p.ground_step) points.push_back({x, y, -1.5, unit(rng), -1});
    std::vector<SceneBox> boxes;
    for (int c = 0; c < p.clusters; ++c) {
      const double angle = 2.0 * std::numbers::pi * (c + unit(rng) * 0.5) / p.clusters, radius = 1.2 + unit(rng);
      const SceneBox box = {radius * std::cos(angle), radius * std::sin(angle), -1.0 + 0.3 * unit(rng), 0.6 + 1.2 * unit(rng), 0.4 + 0.4 * unit(rng),
                            0.5 + unit(rng), (unit(rng) * 2 - 1) * std::numbers::pi};
      boxes.push_back(box);
      const double ch = std::cos(box[6]), sh = std::sin(box[6]);
      for (int k = 0; k < p.points_per_cluster; ++k) {
        const double u = (unit(rng) - 0.5) * box[3], v = (unit(rng) - 0.5) * box[4], w = (unit(rng) - 0.5) * box[5];
        points.push_back({box[0] + ch * u - sh * v, box[1] + sh * u + ch * v, box[2] + w, unit(rng), c});
      }
    }
    add_scene(batch, points, boxes, p.key_rotation, rng, "synthetic/" + std::to_string(s));
  }
  return batch;
}

}  // namespace psa::trainer::test_util
