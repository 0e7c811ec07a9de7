#pragma once
// Voxelisation of a point cloud into the integer coordinates and per-voxel features a sparse tensor is made
// of, plus the inverse map (point -> voxel) that carries per-voxel network outputs back to every point.
// Plain C++ (no torch), so data loaders can run it anywhere; sparse_tensor.hpp batches the results.
#include <cstdint>
#include <string>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::trainer {

enum class VoxelRounding {
  floor,    // coordinate = floor(xyz / voxel_size): MinkowskiEngine's sparse_quantize
  nearest,  // coordinate = round(xyz / voxel_size), halves away from zero (std::round)
};

enum class VoxelReduction {
  first_point,   // features of the lowest-index point in the voxel (deterministic)
  random_point,  // features of one point drawn uniformly per voxel from `seed`
  mean,          // mean x, y, z, intensity of the voxel's points; the representative is the lowest-index point
};

struct VoxelizeParams {
  double voxel_size = 0.1;                             // edge length in metres; PSA pretrains on 0.1 m (SegContrast: 0.05)
  VoxelRounding rounding = VoxelRounding::floor;       // how xyz / voxel_size becomes an integer
  VoxelReduction reduction = VoxelReduction::first_point;  // which features a voxel carries
  std::int64_t max_voxels = 0;                         // 0 = no cap; else keep a seeded random subset of this many
  std::uint64_t seed = 0;                              // drives random_point and the cap, so runs repeat exactly
};

// Parses "floor" / "nearest" and "first" / "random" / "mean"; throws psa::UsageError listing the choices.
VoxelRounding parse_voxel_rounding(const std::string& name);
VoxelReduction parse_voxel_reduction(const std::string& name);

struct Voxelization {
  static constexpr int kFeatureCount = 4;  // x, y, z (metres), intensity: the MinkUNet input of PSA-SSL

  std::vector<std::int32_t> coordinates;     // 3 per voxel (x, y, z), rows in ascending (x, y, z) order
  std::vector<float> features;               // kFeatureCount per voxel
  std::vector<std::int64_t> representative;  // per voxel: index of the point whose features it carries
  std::vector<std::int64_t> point_to_voxel;  // per input point: its voxel row, or -1 (non-finite or capped out)
  std::int64_t dropped_nonfinite = 0;        // points skipped because x, y, z or intensity is NaN/Inf
  std::int64_t dropped_by_cap = 0;           // points whose voxel the max_voxels cap removed

  std::int64_t voxels() const { return static_cast<std::int64_t>(representative.size()); }
};

// Throws psa::Error if the cloud's channels disagree in length, psa::UsageError for a voxel size that is not
// positive and finite, and psa::Error (with the point index) when a coordinate overflows int32 voxels.
Voxelization voxelize(const PointCloud& cloud, const VoxelizeParams& params);

}  // namespace psa::trainer
