// Common-sense cluster filters: each rejection tag triggered by a constructed cluster, the presets, the test
// order, and the local ground estimate they use.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "psa/common/error.hpp"
#include "psa/preprocess/boxes/cluster_filters.hpp"
#include "psa/preprocess/boxes/local_ground.hpp"

using namespace psa::preprocess;

namespace {

// A cluster as the filters see it: an axis-aligned block of points, with the ground at `ground_z`.
ClusterStats block(std::size_t points, float lx, float ly, float z0, float z1, std::optional<double> ground_z = -1.7) {
  ClusterStats s;
  s.points = points;
  s.min_x = 10, s.max_x = 10 + lx;
  s.min_y = 2, s.max_y = 2 + ly;
  s.min_z = z0, s.max_z = z1;
  s.lowest_x = 10, s.lowest_y = 2, s.lowest_z = z0;
  s.ground_z = ground_z;
  return s;
}

psa::Box3D box_of(const ClusterStats& s) {
  psa::Box3D b;
  b.cx = 0.5 * (s.min_x + s.max_x);
  b.cy = 0.5 * (s.min_y + s.max_y);
  b.cz = 0.5 * (s.min_z + s.max_z);
  b.l = s.max_x - s.min_x;
  b.w = s.max_y - s.min_y;
  b.h = s.max_z - s.min_z;
  return b;
}

std::string tag_of(const ClusterStats& s, const ClusterFilterParams& p) {
  return apply_cluster_filters(s, box_of(s), p).tag;
}

}  // namespace

TEST(ClusterFilters, CarSizedClusterPassesEveryPreset) {
  const auto car = block(400, 4.2f, 1.8f, -1.65f, -0.2f);
  for (const auto& name : cluster_filter_preset_names()) {
    const auto v = apply_cluster_filters(car, box_of(car), cluster_filter_preset(name));
    EXPECT_TRUE(v.accepted()) << name << ": " << v.tag << " " << v.reason;
    EXPECT_TRUE(v.reason.empty());
  }
}

TEST(ClusterFilters, EachTagFromAConstructedCluster) {
  ClusterFilterParams psa_filters = cluster_filter_preset("psa");
  EXPECT_EQ(tag_of(block(9, 4, 2, -1.6f, 0), psa_filters), reject::too_few_pts);
  EXPECT_EQ(tag_of(block(0, 0, 0, 0, 0), cluster_filter_preset("none")), reject::too_few_pts);
  EXPECT_EQ(tag_of(block(50, 0.3f, 0.3f, -1.6f, -0.6f), psa_filters), reject::vol_too_small);  // 0.09 m^3
  EXPECT_EQ(tag_of(block(50, 2, 2, 0.0f, 1.0f), psa_filters), reject::floating);  // 1.7 m above the ground
  EXPECT_EQ(tag_of(block(50, 3, 3, -1.7f, -1.25f), psa_filters), reject::below_ground);  // top 0.45 m up
  // Tall enough above the ground, but only 0.3 m high: a sign plate 0.3 m over the road surface.
  EXPECT_EQ(tag_of(block(50, 1, 1, -1.2f, -0.9f), psa_filters), reject::h_too_small);
  ClusterFilterParams tall = psa_filters;
  tall.max_height = 3;
  EXPECT_EQ(tag_of(block(500, 5, 5, -1.7f, 3.0f), tall), reject::h_too_big);
  ClusterFilterParams capped = psa_filters;
  capped.max_extent_volume = 400;
  EXPECT_EQ(tag_of(block(5000, 30, 10, -1.7f, 0.0f), capped), reject::vol_too_big);  // 510 m^3

  const ClusterFilterParams modest = cluster_filter_preset("modest");
  EXPECT_EQ(tag_of(block(50, 0.6f, 0.6f, -1.6f, -0.4f), modest), reject::vol_too_small);  // box 0.43 m^3
  EXPECT_EQ(tag_of(block(3000, 12, 4, -1.7f, 1.0f), modest), reject::vol_too_big);        // box 130 m^3
  EXPECT_EQ(tag_of(block(50, 0.3f, 0.3f, -1.6f, -0.6f), cluster_filter_preset("none")), "accepted");
}

TEST(ClusterFilters, ReasonsCarryTheNumbers) {
  const auto v = apply_cluster_filters(block(9, 4, 2, -1.6f, 0), {}, cluster_filter_preset("psa"));
  EXPECT_EQ(v.reason, "9 points < 10");
  const auto small = block(50, 0.3f, 0.3f, -1.6f, -0.6f);
  EXPECT_EQ(apply_cluster_filters(small, box_of(small), {}).reason, "extent volume 0.09 m^3 < 0.1");
  const auto floating = block(50, 2, 2, 0.0f, 1.0f);
  EXPECT_EQ(apply_cluster_filters(floating, box_of(floating), {}).reason, "lowest point 1.7 m above the ground > 1");
}

TEST(ClusterFilters, TestsRunInTheReferenceOrder) {
  // Fails both the point count and the volume: the point count is reported.
  EXPECT_EQ(tag_of(block(3, 0.1f, 0.1f, 5, 5.1f), cluster_filter_preset("psa")), reject::too_few_pts);
  // Floating and too flat: floating comes first.
  EXPECT_EQ(tag_of(block(50, 1, 1, 2, 2.2f), cluster_filter_preset("psa")), reject::floating);
}

TEST(ClusterFilters, GroundTestsNeedAGroundHeight) {
  const auto floating_no_ground = block(50, 2, 2, 0.0f, 1.0f, std::nullopt);
  EXPECT_EQ(tag_of(floating_no_ground, cluster_filter_preset("psa")), "accepted");
  ClusterFilterParams off = cluster_filter_preset("psa");
  off.use_ground = false;
  EXPECT_EQ(tag_of(block(50, 2, 2, 0.0f, 1.0f), off), "accepted");
}

TEST(ClusterFilters, PresetsAndValidation) {
  const auto psa_p = cluster_filter_preset("psa");
  EXPECT_EQ(psa_p.min_points, 10);
  EXPECT_DOUBLE_EQ(psa_p.min_extent_volume, 0.1);
  EXPECT_DOUBLE_EQ(psa_p.max_lowest_height, 1.0);
  EXPECT_DOUBLE_EQ(psa_p.min_highest_height, 0.5);
  EXPECT_DOUBLE_EQ(psa_p.min_height, 0.4);
  EXPECT_DOUBLE_EQ(psa_p.max_box_volume, 0);
  const auto m = cluster_filter_preset("modest");
  EXPECT_DOUBLE_EQ(m.min_box_volume, 0.5);
  EXPECT_DOUBLE_EQ(m.max_box_volume, 120);
  EXPECT_DOUBLE_EQ(m.min_extent_volume, 0);
  EXPECT_DOUBLE_EQ(m.min_height, 0);
  EXPECT_TRUE(m.use_ground);
  EXPECT_FALSE(cluster_filter_preset("none").use_ground);
  try {
    cluster_filter_preset("strict");
    FAIL();
  } catch (const psa::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("psa, modest, none"), std::string::npos);
  }
  for (const auto& name : cluster_filter_preset_names()) EXPECT_NO_THROW(cluster_filter_preset(name).validate());
  ClusterFilterParams p;
  p.min_points = -1;
  EXPECT_THROW(p.validate(), psa::UsageError);
  p = {};
  p.min_box_volume = 10, p.max_box_volume = 5;
  EXPECT_THROW(p.validate(), psa::UsageError);
  p = {};
  p.min_height = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(p.validate(), psa::UsageError);
  p = {};
  p.max_extent_volume = -3;
  EXPECT_THROW(p.validate(), psa::UsageError);
}

TEST(ClusterFilters, BindsToConfigKeys) {
  ClusterFilterParams p;
  auto bound = bind_params(p);
  auto tree = psa::config::Tree::from_yaml_string("min_points: 25\nmax_box_volume: 80\nuse_ground: false\n", "test");
  bound.apply(tree);
  EXPECT_EQ(p.min_points, 25);
  EXPECT_DOUBLE_EQ(p.max_box_volume, 80);
  EXPECT_FALSE(p.use_ground);
  EXPECT_THROW(bound.apply(psa::config::Tree::from_yaml_string("min_pts: 3\n", "test")), psa::UsageError);
}

TEST(ClusterFilters, MeasureCluster) {
  psa::PointCloud c;
  c.push_back(1, 2, -1.0f, 0);
  c.push_back(3, -1, -1.5f, 0);
  c.push_back(2, 5, 0.5f, 0);
  c.push_back(9, 9, -9.0f, 0);  // not in the cluster
  const std::vector<std::uint32_t> idx{0, 1, 2};
  const auto s = measure_cluster(c, idx);
  EXPECT_EQ(s.points, 3u);
  EXPECT_FLOAT_EQ(s.min_x, 1);
  EXPECT_FLOAT_EQ(s.max_y, 5);
  EXPECT_FLOAT_EQ(s.lowest_x, 3);
  EXPECT_FLOAT_EQ(s.lowest_z, -1.5f);
  EXPECT_DOUBLE_EQ(s.height(), 2.0);
  EXPECT_DOUBLE_EQ(s.extent_volume(), 2.0 * 6.0 * 2.0);
  EXPECT_EQ(measure_cluster(c, {}).points, 0u);
  const std::vector<std::uint32_t> bad{0, 4};
  EXPECT_THROW(measure_cluster(c, bad), psa::Error);
}

TEST(LocalGround, MeanOfTheNearestGroundPoints) {
  psa::PointCloud c;
  std::vector<std::int32_t> labels;
  // Ground at z = -1.7 near the origin and -1.2 on a terrace at x > 20; an object point that must not count.
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 30; ++j) {
      const float x = static_cast<float>(i), y = static_cast<float>(j) - 15;
      c.push_back(x, y, x > 20 ? -1.2f : -1.7f, 0);
      labels.push_back(-2);
    }
  c.push_back(5, 0, -5, 0);
  labels.push_back(3);
  c.push_back(std::numeric_limits<float>::quiet_NaN(), 0, 0, 0);
  labels.push_back(-2);
  LocalGround g(c, labels, {});
  EXPECT_EQ(g.size(), 900u);
  EXPECT_NEAR(*g.height_near(5, 0, -1.0f), -1.7, 1e-6);
  EXPECT_NEAR(*g.height_near(27, 0, -0.5f), -1.2, 1e-6);
  LocalGroundParams all;
  all.neighbours = 2000;  // more than there are: the mean of all of them
  LocalGround g_all(c, labels, all);
  EXPECT_NEAR(*g_all.height_near(0, 0, 0), (630 * -1.7 + 270 * -1.2) / 900, 1e-6);
  const std::vector<std::int32_t> no_ground(c.size(), -1);
  LocalGround none(c, no_ground, {});
  EXPECT_TRUE(none.empty());
  EXPECT_FALSE(none.height_near(0, 0, 0).has_value());
  const std::vector<std::int32_t> short_labels(5, -2);
  try {
    LocalGround bad(c, short_labels, {});
    FAIL();
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("labels has 5 entries, cloud has 902 points"), std::string::npos) << e.what();
  }
  LocalGroundParams zero;
  zero.neighbours = 0;
  EXPECT_THROW(LocalGround(c, labels, zero), psa::UsageError);
}
