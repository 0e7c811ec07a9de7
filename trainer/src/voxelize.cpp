#include "psa/trainer/voxelize.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <utility>

#include "psa/common/error.hpp"
#include "psa/trainer/coordinate_key.hpp"

namespace psa::trainer {

VoxelRounding parse_voxel_rounding(const std::string& name) {
  if (name == "floor") return VoxelRounding::floor;
  if (name == "nearest") return VoxelRounding::nearest;
  throw UsageError("unknown voxel rounding '" + name + "' (choose floor or nearest)");
}

VoxelReduction parse_voxel_reduction(const std::string& name) {
  if (name == "first") return VoxelReduction::first_point;
  if (name == "random") return VoxelReduction::random_point;
  if (name == "mean") return VoxelReduction::mean;
  throw UsageError("unknown voxel reduction '" + name + "' (choose first, random or mean)");
}

namespace {

// Voxel index of one axis; int32 is what the engine's coordinates hold.
std::int32_t to_voxel(double value, const VoxelizeParams& p, std::size_t point) {
  const double scaled = value / p.voxel_size;
  const double v = p.rounding == VoxelRounding::floor ? std::floor(scaled) : std::round(scaled);
  if (v < -2147483648.0 || v > 2147483647.0)
    throw Error("point " + std::to_string(point) + " at " + std::to_string(value) + " m lies outside the int32 voxel range at voxel size " +
                std::to_string(p.voxel_size) + " m");
  return static_cast<std::int32_t>(v);
}

}  // namespace

Voxelization voxelize(const PointCloud& cloud, const VoxelizeParams& params) {
  cloud.check_consistent();
  if (!(params.voxel_size > 0) || !std::isfinite(params.voxel_size))
    throw UsageError("voxel size must be positive and finite, got " + std::to_string(params.voxel_size));
  if (params.max_voxels < 0) throw UsageError("max_voxels must be >= 0, got " + std::to_string(params.max_voxels));

  const std::size_t n = cloud.size();
  Voxelization out;
  out.point_to_voxel.assign(n, -1);

  // Integer coordinates of the finite points, as rows (batch 0, x, y, z) so the shared key packing applies.
  std::vector<std::int32_t> rows;
  std::vector<std::int64_t> kept;  // point index of each row
  rows.reserve(n * kCoordinateColumns);
  kept.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!cloud.is_finite(i)) {
      ++out.dropped_nonfinite;
      continue;
    }
    rows.insert(rows.end(), {0, to_voxel(cloud.x[i], params, i), to_voxel(cloud.y[i], params, i), to_voxel(cloud.z[i], params, i)});
    kept.push_back(static_cast<std::int64_t>(i));
  }
  const auto m = static_cast<std::int64_t>(kept.size());
  const KeyPacking packing(CoordinateBounds::of_rows(rows.data(), m));

  // Sorting (key, point) groups each voxel's points with the lowest point index first.
  std::vector<std::pair<std::int64_t, std::int64_t>> order(static_cast<std::size_t>(m));
  for (std::int64_t r = 0; r < m; ++r) {
    std::int64_t c[kCoordinateColumns];
    for (int k = 0; k < kCoordinateColumns; ++k) c[k] = rows[static_cast<std::size_t>(r * kCoordinateColumns + k)];
    order[static_cast<std::size_t>(r)] = {packing.pack(c), kept[static_cast<std::size_t>(r)]};
  }
  std::sort(order.begin(), order.end());

  // Group boundaries: voxel v owns order[group_begin[v] .. group_begin[v + 1]).
  std::vector<std::size_t> group_begin;
  for (std::size_t j = 0; j < order.size(); ++j)
    if (j == 0 || order[j].first != order[j - 1].first) group_begin.push_back(j);
  const std::size_t groups = group_begin.size();
  group_begin.push_back(order.size());

  // The cap keeps a seeded uniform subset of voxels, still in key order.
  std::mt19937_64 rng(params.seed);
  std::vector<std::size_t> chosen(groups);
  std::iota(chosen.begin(), chosen.end(), std::size_t{0});
  if (params.max_voxels > 0 && groups > static_cast<std::size_t>(params.max_voxels)) {
    const auto cap = static_cast<std::size_t>(params.max_voxels);
    for (std::size_t i = 0; i < cap; ++i) {
      std::uniform_int_distribution<std::size_t> pick(i, groups - 1);
      std::swap(chosen[i], chosen[pick(rng)]);
    }
    chosen.resize(cap);
    std::sort(chosen.begin(), chosen.end());
  }

  const std::size_t v_count = chosen.size();
  out.coordinates.resize(v_count * 3);
  out.features.resize(v_count * Voxelization::kFeatureCount);
  out.representative.resize(v_count);
  std::int64_t assigned = 0;
  for (std::size_t v = 0; v < v_count; ++v) {
    const std::size_t g = chosen[v];
    const std::size_t begin = group_begin[g], end = group_begin[g + 1];
    std::int32_t c[kCoordinateColumns];
    packing.unpack(order[begin].first, c);
    std::copy(c + 1, c + 4, out.coordinates.begin() + static_cast<std::ptrdiff_t>(v * 3));

    std::size_t rep = begin;
    if (params.reduction == VoxelReduction::random_point) {
      std::uniform_int_distribution<std::size_t> pick(begin, end - 1);
      rep = pick(rng);
    }
    const auto rep_point = static_cast<std::size_t>(order[rep].second);
    out.representative[v] = order[rep].second;
    float* f = out.features.data() + v * Voxelization::kFeatureCount;
    if (params.reduction == VoxelReduction::mean) {
      double sum[Voxelization::kFeatureCount] = {0, 0, 0, 0};
      for (std::size_t j = begin; j < end; ++j) {
        const auto p = static_cast<std::size_t>(order[j].second);
        sum[0] += cloud.x[p];
        sum[1] += cloud.y[p];
        sum[2] += cloud.z[p];
        sum[3] += cloud.intensity[p];
      }
      for (int k = 0; k < Voxelization::kFeatureCount; ++k) f[k] = static_cast<float>(sum[k] / static_cast<double>(end - begin));
    } else {
      f[0] = cloud.x[rep_point];
      f[1] = cloud.y[rep_point];
      f[2] = cloud.z[rep_point];
      f[3] = cloud.intensity[rep_point];
    }
    for (std::size_t j = begin; j < end; ++j) out.point_to_voxel[static_cast<std::size_t>(order[j].second)] = static_cast<std::int64_t>(v);
    assigned += static_cast<std::int64_t>(end - begin);
  }
  out.dropped_by_cap = m - assigned;
  return out;
}

}  // namespace psa::trainer
