// Voxelisation: rounding, merging of points that share a voxel, reductions, the seeded cap, non-finite points,
// the inverse map, batching, and a real KITTI scan.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <set>
#include <tuple>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/sparse_tensor.hpp"
#include "psa/trainer/voxelize.hpp"
#include "test_support.hpp"

namespace psa::trainer {
namespace {

PointCloud cloud_of(const std::vector<std::array<float, 4>>& points) {
  PointCloud c;
  for (const auto& p : points) c.push_back(p[0], p[1], p[2], p[3]);
  return c;
}

PointCloud read_kitti(const std::filesystem::path& path) {
  const std::string bytes = read_file(path);
  PointCloud c;
  for (std::size_t i = 0; i + 16 <= bytes.size(); i += 16) {
    float r[4];
    std::memcpy(r, bytes.data() + i, 16);
    c.push_back(r[0], r[1], r[2], r[3]);
  }
  return c;
}

TEST(Voxelize, FloorAndNearestRounding) {
  const PointCloud c = cloud_of({{-0.05f, 0.04f, 0.06f, 1}, {0.149f, -0.151f, 0.0f, 2}});
  VoxelizeParams p;
  p.voxel_size = 0.1;
  const Voxelization floor_v = voxelize(c, p);
  ASSERT_EQ(floor_v.voxels(), 2);
  // Rows are sorted by (x, y, z): the point at x = -0.05 comes first.
  EXPECT_EQ(std::vector<int>(floor_v.coordinates.begin(), floor_v.coordinates.end()), (std::vector<int>{-1, 0, 0, 1, -2, 0}));
  p.rounding = VoxelRounding::nearest;
  const Voxelization near_v = voxelize(c, p);
  EXPECT_EQ(std::vector<int>(near_v.coordinates.begin(), near_v.coordinates.end()), (std::vector<int>{-1, 0, 1, 1, -2, 0}));
}

TEST(Voxelize, PointsSharingAVoxelAreMergedWithTheFirstAsRepresentative) {
  const PointCloud c = cloud_of({{0.52f, 0.51f, 0.5f, 9}, {0.11f, 0.1f, 0.1f, 1}, {0.55f, 0.58f, 0.59f, 3}, {0.51f, 0.52f, 0.53f, 6}});
  VoxelizeParams p;
  const Voxelization v = voxelize(c, p);
  ASSERT_EQ(v.voxels(), 2);
  EXPECT_EQ(v.point_to_voxel, (std::vector<std::int64_t>{1, 0, 1, 1}));
  EXPECT_EQ(v.representative, (std::vector<std::int64_t>{1, 0}));
  EXPECT_FLOAT_EQ(v.features[4 + 3], 9.0f);  // voxel 1 carries point 0's intensity
  p.reduction = VoxelReduction::mean;
  const Voxelization m = voxelize(c, p);
  EXPECT_NEAR(m.features[4 + 0], (0.52 + 0.55 + 0.51) / 3, 1e-6);
  EXPECT_NEAR(m.features[4 + 3], 6.0, 1e-6);
  EXPECT_EQ(m.representative[1], 0);
}

TEST(Voxelize, RandomRepresentativeIsSeededAndInsideItsVoxel) {
  PointCloud c;
  for (int i = 0; i < 400; ++i) c.push_back(0.01f * static_cast<float>(i % 20), 0.3f * static_cast<float>(i / 20), 0.0f, static_cast<float>(i));
  VoxelizeParams p;
  p.reduction = VoxelReduction::random_point;
  p.seed = 5;
  const Voxelization a = voxelize(c, p), b = voxelize(c, p);
  EXPECT_EQ(a.representative, b.representative);
  for (std::int64_t v = 0; v < a.voxels(); ++v) EXPECT_EQ(a.point_to_voxel[static_cast<std::size_t>(a.representative[static_cast<std::size_t>(v)])], v);
  p.seed = 6;
  EXPECT_NE(voxelize(c, p).representative, a.representative);
  const Voxelization first = voxelize(c, VoxelizeParams{});
  EXPECT_NE(first.representative, a.representative);
}

TEST(Voxelize, CapKeepsASeededSubsetInOrder) {
  PointCloud c;
  for (int i = 0; i < 40; ++i) c.push_back(static_cast<float>(i % 20), 0, 0, 0);  // 20 voxels, 2 points each
  VoxelizeParams p;
  p.voxel_size = 1.0;
  p.max_voxels = 5;
  p.seed = 11;
  const Voxelization v = voxelize(c, p);
  ASSERT_EQ(v.voxels(), 5);
  EXPECT_EQ(v.dropped_by_cap, 30);
  for (std::int64_t i = 1; i < v.voxels(); ++i) EXPECT_LT(v.coordinates[static_cast<std::size_t>(3 * (i - 1))], v.coordinates[static_cast<std::size_t>(3 * i)]);
  EXPECT_EQ(std::count(v.point_to_voxel.begin(), v.point_to_voxel.end(), -1), 30);
  EXPECT_EQ(voxelize(c, p).coordinates, v.coordinates);
  p.seed = 12;
  EXPECT_NE(voxelize(c, p).coordinates, v.coordinates);
  p.max_voxels = 100;
  EXPECT_EQ(voxelize(c, p).voxels(), 20);
}

TEST(Voxelize, NonFinitePointsAreDroppedAndCounted) {
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const PointCloud c = cloud_of({{nan, 0, 0, 0}, {1, 1, 1, 0}, {0, inf, 0, 0}, {0, 0, 0, nan}});
  const Voxelization v = voxelize(c, VoxelizeParams{});
  EXPECT_EQ(v.voxels(), 1);
  EXPECT_EQ(v.dropped_nonfinite, 3);
  EXPECT_EQ(v.point_to_voxel, (std::vector<std::int64_t>{-1, 0, -1, -1}));
}

TEST(Voxelize, EmptyCloudAndBadInput) {
  const Voxelization v = voxelize(PointCloud{}, VoxelizeParams{});
  EXPECT_EQ(v.voxels(), 0);
  EXPECT_TRUE(v.point_to_voxel.empty());
  const PointCloud one = cloud_of({{1, 2, 3, 4}});
  for (double bad : {0.0, -0.1, std::nan("")}) {
    VoxelizeParams p;
    p.voxel_size = bad;
    EXPECT_THROW(voxelize(one, p), UsageError);
  }
  VoxelizeParams capped;
  capped.max_voxels = -1;
  EXPECT_THROW(voxelize(one, capped), UsageError);
  PointCloud broken = one;
  broken.y.push_back(1);
  EXPECT_THROW(voxelize(broken, VoxelizeParams{}), Error);
  try {
    voxelize(cloud_of({{0, 0, 0, 0}, {1e12f, 0, 0, 0}}), VoxelizeParams{});
    FAIL() << "expected an overflow error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("point 1"), std::string::npos) << e.what();
  }
  EXPECT_EQ(parse_voxel_rounding("nearest"), VoxelRounding::nearest);
  EXPECT_EQ(parse_voxel_reduction("mean"), VoxelReduction::mean);
  EXPECT_THROW(parse_voxel_reduction("median"), UsageError);
}

TEST(Voxelize, BatchAndInverseMap) {
  const Voxelization a = voxelize(cloud_of({{0.01f, 0, 0, 1}, {5, 5, 5, 2}, {0.02f, 0.01f, 0, 3}}), VoxelizeParams{});
  const Voxelization b = voxelize(cloud_of({{0, 0, 0, 7}}), VoxelizeParams{});
  const VoxelBatch batch = make_voxel_batch({&a, &b}, at::TensorOptions().dtype(at::kDouble));
  EXPECT_EQ(batch.row_offsets, (std::vector<std::int64_t>{0, 2, 3}));
  EXPECT_EQ(batch.tensor.batch_size(), 2);
  EXPECT_EQ(batch.tensor.features().scalar_type(), at::kDouble);
  EXPECT_EQ(batch.tensor.coordinates()[2][0].item<int>(), 1);
  // Per-point rows through the inverse map: points 0 and 2 share voxel 0.
  const at::Tensor per_voxel = at::arange(3, at::kDouble).unsqueeze(1);
  EXPECT_TRUE(voxel_to_point_features(per_voxel, a, 0).equal(at::tensor({0.0, 1.0, 0.0}, at::kDouble).unsqueeze(1)));
  EXPECT_TRUE(voxel_to_point_features(per_voxel, b, 2).equal(at::tensor({2.0}, at::kDouble).unsqueeze(1)));
  EXPECT_THROW(voxel_to_point_features(per_voxel, a, 2), Error);
}

TEST(Voxelize, RealKittiScanAtTenCentimetres) {
  PSA_REQUIRE_REAL_FRAME(path, "semkitti_00_000000.bin");
  const PointCloud cloud = read_kitti(path);
  const Voxelization v = voxelize(cloud, VoxelizeParams{});
  EXPECT_GT(v.voxels(), 20000);
  EXPECT_LT(v.voxels(), 70000);
  std::set<std::tuple<int, int, int>> seen;
  for (std::int64_t i = 0; i < v.voxels(); ++i) {
    const auto* c = v.coordinates.data() + 3 * i;
    EXPECT_TRUE(seen.emplace(c[0], c[1], c[2]).second);
  }
  for (std::size_t i = 0; i < cloud.size(); i += 97) {
    const std::int64_t vox = v.point_to_voxel[i];
    ASSERT_GE(vox, 0);
    const auto* c = v.coordinates.data() + 3 * vox;
    EXPECT_EQ(c[0], static_cast<int>(std::floor(cloud.x[i] / 0.1)));
    EXPECT_EQ(c[2], static_cast<int>(std::floor(cloud.z[i] / 0.1)));
  }
  VoxelizeParams capped;
  capped.max_voxels = 20000;
  EXPECT_EQ(voxelize(cloud, capped).voxels(), 20000);
}

}  // namespace
}  // namespace psa::trainer
