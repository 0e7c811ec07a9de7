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

void check_voxelize_params(const VoxelizeParams& params) {
  if (!(params.voxel_size > 0) || !std::isfinite(params.voxel_size))
    throw UsageError("voxel size must be positive and finite, got " + std::to_string(params.voxel_size));
  if (params.max_voxels < 0) throw UsageError("max_voxels must be >= 0, got " + std::to_string(params.max_voxels));
}

// Integer coordinates of the finite points, as rows (batch 0, x, y, z) so the shared key packing applies.
struct VoxelRows {
  std::vector<std::int32_t> rows;
  std::vector<std::int64_t> point;  // point index of each row
  std::int64_t count() const { return static_cast<std::int64_t>(point.size()); }
};

VoxelRows voxel_rows(const PointCloud& cloud, const VoxelizeParams& params, std::int64_t& dropped_nonfinite) {
  const std::size_t n = cloud.size();
  VoxelRows out;
  out.rows.reserve(n * kCoordinateColumns);
  out.point.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!cloud.is_finite(i)) {
      ++dropped_nonfinite;
      continue;
    }
    out.rows.insert(out.rows.end(),
                    {0, to_voxel(cloud.x[i], params, i), to_voxel(cloud.y[i], params, i), to_voxel(cloud.z[i], params, i)});
    out.point.push_back(static_cast<std::int64_t>(i));
  }
  return out;
}

// The points sorted by (voxel key, point index), which groups each voxel's points with the lowest index first;
// voxel g owns order[group_begin[g] .. group_begin[g + 1]).
struct VoxelGroups {
  std::vector<std::pair<std::int64_t, std::int64_t>> order;  // (packed key, point index)
  std::vector<std::size_t> group_begin;                      // one per voxel, plus the end
  std::size_t count() const { return group_begin.size() - 1; }
};

VoxelGroups group_by_voxel(const VoxelRows& rows, const KeyPacking& packing) {
  const std::int64_t m = rows.count();
  VoxelGroups g;
  g.order.resize(static_cast<std::size_t>(m));
  for (std::int64_t r = 0; r < m; ++r) {
    std::int64_t c[kCoordinateColumns];
    for (int k = 0; k < kCoordinateColumns; ++k) c[k] = rows.rows[static_cast<std::size_t>(r * kCoordinateColumns + k)];
    g.order[static_cast<std::size_t>(r)] = {packing.pack(c), rows.point[static_cast<std::size_t>(r)]};
  }
  std::sort(g.order.begin(), g.order.end());
  for (std::size_t j = 0; j < g.order.size(); ++j)
    if (j == 0 || g.order[j].first != g.order[j - 1].first) g.group_begin.push_back(j);
  g.group_begin.push_back(g.order.size());
  return g;
}

// The voxels kept: all, or under the cap a seeded uniform subset, still in key order.
std::vector<std::size_t> choose_voxels(std::size_t groups, const VoxelizeParams& params, std::mt19937_64& rng) {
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
  return chosen;
}

// One voxel's features (x y z intensity) from the points order[begin, end): the first or a random point's, or
// their mean; returns the representative point.
std::int64_t reduce_voxel(const PointCloud& cloud, const VoxelGroups& g, std::size_t begin, std::size_t end,
                          const VoxelizeParams& params, std::mt19937_64& rng, float* features) {
  std::size_t rep = begin;
  if (params.reduction == VoxelReduction::random_point) {
    std::uniform_int_distribution<std::size_t> pick(begin, end - 1);
    rep = pick(rng);
  }
  const auto rep_point = static_cast<std::size_t>(g.order[rep].second);
  if (params.reduction == VoxelReduction::mean) {
    double sum[Voxelization::kFeatureCount] = {0, 0, 0, 0};
    for (std::size_t j = begin; j < end; ++j) {
      const auto p = static_cast<std::size_t>(g.order[j].second);
      sum[0] += cloud.x[p];
      sum[1] += cloud.y[p];
      sum[2] += cloud.z[p];
      sum[3] += cloud.intensity[p];
    }
    for (int k = 0; k < Voxelization::kFeatureCount; ++k)
      features[k] = static_cast<float>(sum[k] / static_cast<double>(end - begin));
  } else {
    features[0] = cloud.x[rep_point];
    features[1] = cloud.y[rep_point];
    features[2] = cloud.z[rep_point];
    features[3] = cloud.intensity[rep_point];
  }
  return g.order[rep].second;
}

}  // namespace

Voxelization voxelize(const PointCloud& cloud, const VoxelizeParams& params) {
  cloud.check_consistent();
  check_voxelize_params(params);
  Voxelization out;
  out.point_to_voxel.assign(cloud.size(), -1);
  const VoxelRows rows = voxel_rows(cloud, params, out.dropped_nonfinite);
  const KeyPacking packing(CoordinateBounds::of_rows(rows.rows.data(), rows.count()));
  const VoxelGroups groups = group_by_voxel(rows, packing);
  std::mt19937_64 rng(params.seed);
  const std::vector<std::size_t> chosen = choose_voxels(groups.count(), params, rng);

  out.coordinates.resize(chosen.size() * 3);
  out.features.resize(chosen.size() * Voxelization::kFeatureCount);
  out.representative.resize(chosen.size());
  std::int64_t assigned = 0;
  for (std::size_t v = 0; v < chosen.size(); ++v) {
    const std::size_t begin = groups.group_begin[chosen[v]], end = groups.group_begin[chosen[v] + 1];
    std::int32_t c[kCoordinateColumns];
    packing.unpack(groups.order[begin].first, c);
    std::copy(c + 1, c + 4, out.coordinates.begin() + static_cast<std::ptrdiff_t>(v * 3));
    out.representative[v] = reduce_voxel(cloud, groups, begin, end, params, rng,
                                         out.features.data() + v * Voxelization::kFeatureCount);
    for (std::size_t j = begin; j < end; ++j)
      out.point_to_voxel[static_cast<std::size_t>(groups.order[j].second)] = static_cast<std::int64_t>(v);
    assigned += static_cast<std::int64_t>(end - begin);
  }
  out.dropped_by_cap = rows.count() - assigned;
  return out;
}

}  // namespace psa::trainer
